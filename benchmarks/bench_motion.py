#!/usr/bin/env python
"""Speed benchmarks of the motion-model package ``dmp_pipeline`` against its peers.

Run from the repository root::

    python benchmarks/bench_motion.py            # full run (~2 min on 2 cores)
    python benchmarks/bench_motion.py --quick    # smoke run (~20 s): fewer repeats, 1 DOF in the GMM sweep
    python benchmarks/bench_motion.py --json results.json

Benchmarks (all peers are measured in the same run, interleaved with ours):

1. GMM + BIC sweep over K = 1..10 on the (phase, forcing) data of 7 DOF x 5 demos
   x 1000 samples: ``dmp_pipeline.gmm.fit_gmm_bic`` against scikit-learn
   ``GaussianMixture(covariance_type="full")`` fitted for every K plus ``.bic``;
   mean log-likelihood per sample for every (DOF, K); end-to-end
   ``GMMDMP(max_components=10).fit``.
2. Rollout of a 7-DOF, 1000-sample motion: ``GMMDMP.rollout`` against
   ``movement_primitives.dmp.DMP.open_loop`` (every available step function) and
   a plain numpy Euler loop of eq. (4); each method's max abs position error
   against its own 10x finer-step reference.
3. GMR at 1000 phases for a K = 10 mixture: ``dmp_pipeline.gmr.gmr`` against
   ``gmr.GMM.predict``.

Times are ``time.perf_counter`` wall-clock seconds, garbage collector off while
timing; the table shows the minimum over repeats (median in brackets); ratios
are peer time / our time (> 1: ours is faster), computed from the minima.
Thread settings are reported, never changed.
"""

from __future__ import annotations

import argparse
import copy
import gc
import hashlib
import inspect
import json
import os
import platform
import sys
import time
import warnings
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import scipy  # noqa: E402
import sklearn  # noqa: E402
from _versions import package_version  # noqa: E402
from sklearn.exceptions import ConvergenceWarning  # noqa: E402
from sklearn.mixture import GaussianMixture  # noqa: E402

import dmp_pipeline  # noqa: E402
from dmp_pipeline import GMMDMP  # noqa: E402
from dmp_pipeline.dmp import integrate_reference, phase  # noqa: E402
from dmp_pipeline.gmm import bic_score, fit_gmm, fit_gmm_bic  # noqa: E402
from dmp_pipeline.gmr import gmr as our_gmr  # noqa: E402
from dmp_pipeline.synthetic import synthetic_demos  # noqa: E402

N_DEMOS, N_DOF, N_SAMPLES, NOISE, DATA_SEED = 5, 7, 1000, 1e-3, 0
MAX_K = 10
LL_SLACK = 1e-3          # "ours >= sklearn - 1e-3" in mean log-likelihood per sample
TARGET_GMM = 20.0        # ours at least 20x faster than scikit-learn (issue 11; it was 5x)
TARGET_ROLLOUT = 10.0    # ours at least 10x faster than movement_primitives
ROLLOUT_SAMPLES = 1000
FINE = 10                # fine-step references use a 10x smaller step


# ----------------------------------------------------------------------------- helpers
def measure(fn, repeats: int, *, number: int = 1, warmup: int = 1) -> dict:
    """Run ``fn`` ``warmup`` times, then time ``repeats`` batches of ``number`` calls.

    Returns per-call seconds: ``min``, ``median`` and the list ``times``.
    """
    for _ in range(warmup):
        fn()
    times = []
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            start = time.perf_counter()
            for _ in range(number):
                fn()
            times.append((time.perf_counter() - start) / number)
    finally:
        if gc_was_enabled:
            gc.enable()
    return stats(times)


def stats(times: list[float]) -> dict:
    return {"min": float(np.min(times)), "median": float(np.median(times)),
            "times": [float(t) for t in times]}


class Timer:
    """Context manager: wall-clock seconds of one block, gc disabled inside."""

    def __enter__(self) -> Timer:
        self._gc = gc.isenabled()
        gc.disable()
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc) -> None:
        self.seconds = time.perf_counter() - self.start
        if self._gc:
            gc.enable()


def fmt_time(seconds: float) -> str:
    if seconds >= 1.0:
        return f"{seconds:.3f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e6:.1f} us"


def fmt_stat(stat: dict) -> str:
    return f"{fmt_time(stat['min'])} ({fmt_time(stat['median'])})"


def print_table(title: str, header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(str(row[i])) for row in [header] + rows) for i in range(len(header))]
    line = "  ".join("-" * w for w in widths)
    print(f"\n{title}")
    print("  ".join(str(h).ljust(w) for h, w in zip(header, widths, strict=True)))
    print(line)
    for row in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)))


def default_of(func, name: str):
    return inspect.signature(func).parameters[name].default


def environment() -> dict:
    try:
        from threadpoolctl import threadpool_info
        pools = [{k: p.get(k) for k in ("user_api", "internal_api", "prefix", "num_threads",
                                        "version", "threading_layer")} for p in threadpool_info()]
    except ImportError:
        pools = "threadpoolctl not installed"
    cpu_model = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu_model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    sources = sorted((REPO / "dmp_pipeline").glob("*.py"))
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()[:16]
    return {
        "date_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu_model": cpu_model,
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "loadavg_start": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "versions": {
            "numpy": np.__version__, "scipy": scipy.__version__, "scikit-learn": sklearn.__version__,
            "gmr": package_version("gmr"), "movement-primitives": package_version("movement-primitives"),
            "pytransform3d": package_version("pytransform3d"), "dmp_pipeline": dmp_pipeline.__version__,
        },
        "dmp_pipeline_sources_sha256_16": digest,
        "thread_env": {k: os.environ.get(k, "unset") for k in
                       ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                        "OMP_WAIT_POLICY", "GOMP_SPINCOUNT")},
        "threadpools": pools,
    }


def print_environment(env: dict) -> None:
    print("Environment")
    print(f"  date (UTC)     {env['date_utc']}")
    print(f"  python         {env['python']} on {env['platform']}")
    print(f"  cpu            {env['cpu_model']}; os.cpu_count={env['cpu_count']}, "
          f"affinity={env['cpu_affinity']}; loadavg at start {env['loadavg_start']}")
    print("  versions       " + ", ".join(f"{k} {v}" for k, v in env["versions"].items()))
    print(f"  dmp_pipeline   sources sha256[:16] = {env['dmp_pipeline_sources_sha256_16']}")
    print("  thread env     " + ", ".join(f"{k}={v}" for k, v in env["thread_env"].items())
          + "  (not changed by this script)")
    if isinstance(env["threadpools"], list):
        for pool in env["threadpools"]:
            print(f"  threadpool     {pool['internal_api']} ({pool['user_api']}) "
                  f"{pool['version'] or ''} num_threads={pool['num_threads']} [{pool['prefix']}]")
    else:
        print(f"  threadpools    {env['threadpools']}")


# ----------------------------------------------------------------------------- benchmark 1
def gmm_data() -> tuple[object, np.ndarray, np.ndarray]:
    demos = synthetic_demos(N_DEMOS, N_DOF, N_SAMPLES, noise=NOISE, seed=DATA_SEED)
    training = GMMDMP(n_components=1).fit(demos)
    u = -np.log(training.phase_data_) / training.alpha1     # phase_coordinate="log"
    return demos, u, training.forcing_data_


def bench_gmm(demos, u: np.ndarray, forcing: np.ndarray, *, dofs: list[int], repeats: int,
              budget: float, fit_repeats: int) -> tuple[dict, GMMDMP]:
    """Benchmark 1. Up to ``repeats`` interleaved repeats; a repeat is started only while the
    sweep has run for less than ``budget`` seconds (a busy machine can slow sklearn 10x)."""
    n = u.size
    ours_default_tol = default_of(fit_gmm, "tol")
    model_tol = default_of(GMMDMP.__init__, "tol")
    sk_tol = GaussianMixture().tol
    variants: dict[str, dict] = {f"ours tol={ours_default_tol:g} (fit_gmm_bic default)": {}}
    if model_tol != ours_default_tol:
        variants[f"ours tol={model_tol:g} (GMMDMP default)"] = {"tol": model_tol}
    if sk_tol not in (ours_default_tol, model_tol):
        variants[f"ours tol={sk_tol:g} (= sklearn tol)"] = {"tol": sk_tol}
    names = list(variants)
    data = {dof: np.column_stack([u, forcing[:, dof]]) for dof in dofs}

    def run_ours(dof: int, kwargs: dict):
        return fit_gmm_bic(data[dof], MAX_K, rng=dof, **kwargs)

    def run_sklearn(dof: int):
        fitted = []
        for k in range(1, MAX_K + 1):
            g = GaussianMixture(n_components=k, covariance_type="full", random_state=0).fit(data[dof])
            fitted.append((g, g.bic(data[dof])))
        return fitted

    with warnings.catch_warnings():             # warm-up (imports, first-call costs)
        warnings.simplefilter("ignore", ConvergenceWarning)
        fit_gmm_bic(data[dofs[0]], 2, rng=0)
        GaussianMixture(n_components=2, covariance_type="full", random_state=0).fit(data[dofs[0]])

    totals = {name: [] for name in names + ["sklearn"]}
    ours_out: dict[str, dict[int, tuple]] = {name: {} for name in names}
    sk_out: dict[int, list] = {}
    n_sk_warnings = 0
    sweep_start = time.perf_counter()
    for rep in range(repeats):
        if rep and time.perf_counter() - sweep_start > budget:
            print(f"    [1] stopping after {rep} repeat(s): sweep exceeded its {budget:g} s budget")
            break
        rep_time = dict.fromkeys(totals, 0.0)
        for dof in dofs:
            jobs = [(name, variants[name]) for name in names] + [("sklearn", None)]
            if rep % 2:                          # alternate the order between repeats
                jobs.reverse()
            for name, kwargs in jobs:
                if name == "sklearn":
                    with warnings.catch_warnings(record=True) as caught:
                        warnings.simplefilter("always", ConvergenceWarning)
                        with Timer() as timer:
                            result = run_sklearn(dof)
                    n_sk_warnings += sum(issubclass(w.category, ConvergenceWarning) for w in caught)
                    sk_out[dof] = result
                else:
                    with Timer() as timer:
                        result = run_ours(dof, kwargs)
                    ours_out[name][dof] = result
                rep_time[name] += timer.seconds
        for name, seconds in rep_time.items():
            totals[name].append(seconds)

    # per-(DOF, K) mean log-likelihood per sample; ours from the sweep's BIC scores
    # (bic = -2 LL + p log N, inverted with the library's own bic_score), sklearn from .score
    k_values = np.arange(1, MAX_K + 1)
    penalty = np.array([bic_score(0.0, int(k), n) for k in k_values])
    ll_ours = {name: np.array([-(ours_out[name][d][1] - penalty) / (2 * n) for d in dofs])
               for name in names}
    ll_sk = np.array([[g.score(data[d]) for g, _ in sk_out[d]] for d in dofs])
    sk_converged = np.array([[g.converged_ for g, _ in sk_out[d]] for d in dofs])
    sk_iters = np.array([[g.n_iter_ for g, _ in sk_out[d]] for d in dofs])
    chosen_sk = [int(np.argmin([b for _, b in sk_out[d]]) + 1) for d in dofs]
    chosen_ours = {name: [int(ours_out[name][d][0].n_components) for d in dofs] for name in names}

    # cross-check of the BIC inversion: refit one (DOF, K) with fit_gmm and the sweep's child seed
    check_dof, check_k = dofs[0], 5
    child_seed = int(np.random.default_rng(check_dof).integers(0, 2**63 - 1, size=MAX_K)[check_k - 1])
    refit = fit_gmm(data[check_dof], check_k, rng=child_seed).log_likelihood / n
    check = {"dof": check_dof, "K": check_k, "fit_gmm": float(refit),
             "from_bic": float(ll_ours[names[0]][0, check_k - 1]),
             "abs_diff": float(abs(refit - ll_ours[names[0]][0, check_k - 1]))}

    # end-to-end GMMDMP fit (all 7 DOF, BIC sweep K = 1..10); the first fit is kept for benchmark 2
    fit_times, model = [], None
    for _ in range(fit_repeats):
        with Timer() as timer:
            fitted = GMMDMP(max_components=MAX_K).fit(demos)
        fit_times.append(timer.seconds)
        model = model or fitted
    # end-to-end with the library's defaults (the derivative estimator and the BIC search of issue 11)
    default_times, default_model = [], None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                  # ModelSelectionWarning is reported below
        for _ in range(fit_repeats):
            with Timer() as timer:
                default_model = GMMDMP().fit(demos)
            default_times.append(timer.seconds)

    result = {
        "dofs": dofs, "n_samples": n, "k_values": k_values.tolist(), "repeats": len(totals["sklearn"]),
        "variants": names, "tolerances": {"fit_gmm_default": ours_default_tol, "GMMDMP_default": model_tol,
                                          "sklearn_default": sk_tol},
        "time": {name: stats(t) for name, t in totals.items()},
        "speedup_vs_sklearn": {name: float(np.min(totals["sklearn"]) / np.min(totals[name]))
                               for name in names},
        "mean_ll_per_K": {**{name: ll_ours[name].mean(axis=0).tolist() for name in names},
                          "sklearn": ll_sk.mean(axis=0).tolist()},
        "ll_per_dof_K": {**{name: ll_ours[name].tolist() for name in names}, "sklearn": ll_sk.tolist()},
        "pairs_ours_ge_sklearn": {name: int(np.sum(ll_ours[name] >= ll_sk - LL_SLACK)) for name in names},
        "pairs_total": int(ll_sk.size),
        "worst_ll_deficit": {name: float(np.max(ll_sk - ll_ours[name])) for name in names},
        "bic_chosen_K": {**chosen_ours, "sklearn": chosen_sk},
        "sklearn_not_converged": int(np.sum(~sk_converged)), "sklearn_convergence_warnings": n_sk_warnings,
        "sklearn_total_iterations": int(sk_iters.sum()),
        "ll_check": check,
        "gmmdmp_fit": {**stats(fit_times), "n_components": model.n_components_.tolist()},
        "gmmdmp_default_fit": {**stats(default_times), "n_components": default_model.n_components_.tolist(),
                               "max_components": int(default_model.max_components),
                               "bic_patience": default_model.bic_patience,
                               "at_cap": default_model.bic_at_cap_.tolist()},
    }
    return result, model


def report_gmm(res: dict) -> None:
    names = res["variants"]
    rows = [[name, fmt_stat(res["time"][name]), f"{res['speedup_vs_sklearn'][name]:.2f}x",
             f">= {TARGET_GMM:g}x", "yes" if res["speedup_vs_sklearn"][name] >= TARGET_GMM else "NO"]
            for name in names]
    rows.append(["sklearn GaussianMixture(full) + .bic", fmt_stat(res["time"]["sklearn"]), "1.00x", "", ""])
    print_table(f"[1] GMM + BIC sweep K=1..{MAX_K}, DOFs {res['dofs']}, N={res['n_samples']} "
                f"(total over DOFs; min (median) of {res['repeats']})",
                ["method", "time", "speed vs sklearn", "target", "met"], rows)
    header = ["K"] + [n.split(" (")[0] for n in names] + ["sklearn"]
    rows = []
    for i, k in enumerate(res["k_values"]):
        rows.append([str(k)] + [f"{res['mean_ll_per_K'][n][i]:.4f}" for n in names]
                    + [f"{res['mean_ll_per_K']['sklearn'][i]:.4f}"])
    print_table("    mean log-likelihood per sample, averaged over DOFs (higher is better)", header, rows)
    for name in names:
        print(f"    {name}: ours >= sklearn - {LL_SLACK:g} in {res['pairs_ours_ge_sklearn'][name]}"
              f"/{res['pairs_total']} (DOF, K) pairs; worst deficit {res['worst_ll_deficit'][name]:.2e}; "
              f"BIC-chosen K {res['bic_chosen_K'][name]}")
    print(f"    sklearn: BIC-chosen K {res['bic_chosen_K']['sklearn']}; not converged "
          f"{res['sklearn_not_converged']}/{res['pairs_total']}; {res['sklearn_total_iterations']} EM iterations")
    c = res["ll_check"]
    print(f"    check: fit_gmm(DOF {c['dof']}, K={c['K']}) mean LL {c['fit_gmm']:.6f} vs from BIC "
          f"{c['from_bic']:.6f} (|diff| {c['abs_diff']:.1e})")
    g = res["gmmdmp_fit"]
    print(f"    GMMDMP(max_components={MAX_K}).fit(demos), 7 DOF end to end: {fmt_stat(g)} "
          f"over {len(g['times'])}; chosen K {g['n_components']}")
    d = res["gmmdmp_default_fit"]
    print(f"    GMMDMP() (defaults: max_components={d['max_components']}, bic_patience={d['bic_patience']}, "
          f"smoothing auto), 7 DOF end to end: {fmt_stat(d)}; chosen K {d['n_components']}, "
          f"at the cap {sum(d['at_cap'])}/{len(d['at_cap'])}")


# ----------------------------------------------------------------------------- benchmark 2
def numpy_euler(t: np.ndarray, start: np.ndarray, goal: np.ndarray, tau: float, params,
                scale: np.ndarray, forcing: np.ndarray) -> np.ndarray:
    """Semi-implicit Euler of eq. (4) (a Python loop, vectorised over DOFs); forcing precomputed.

    tau dzeta1/dt = zeta2, tau dzeta2/dt = l1 (zeta4 - zeta1) - l2 zeta2 + s zeta3 f;
    zeta3 and zeta4 (eqs. 1c, 3) in closed form. Returns positions (T, n_dof).
    """
    z3 = np.exp(-params.alpha1 * t / tau)[:, None]
    z4 = goal + (start - goal) * np.exp(-params.alpha2 * t / tau)[:, None]
    drive = params.l1 * z4 + scale * z3 * forcing
    gain = np.diff(t) / tau
    l1, l2 = params.l1, params.l2
    q = np.empty_like(forcing)
    z1 = np.array(start, dtype=float)
    z2 = np.zeros_like(z1)
    q[0] = z1
    for k in range(t.size - 1):
        z2 = z2 + gain[k] * (drive[k] - l1 * z1 - l2 * z2)
        z1 = z1 + gain[k] * z2
        q[k + 1] = z1
    return q


def mean_demo(demos, n: int) -> np.ndarray:
    """Demonstrations resampled on a common normalised time grid of n samples and averaged."""
    s = np.linspace(0.0, 1.0, n)
    return np.mean([np.column_stack([np.interp(s, t / t[-1], q[:, j]) for j in range(q.shape[1])])
                    for t, q in zip(demos.times, demos.positions, strict=True)], axis=0)


def coarse_error(t: np.ndarray, y: np.ndarray, t_fine: np.ndarray, y_fine: np.ndarray) -> float:
    """max |y - y_fine| on the coarse grid (fine grid sliced if aligned, else interpolated)."""
    sliced_t = t_fine[::FINE][: t.size]
    if sliced_t.size == t.size and np.max(np.abs(sliced_t - t)) < 1e-9:
        ref = y_fine[::FINE][: t.size]
    else:
        ref = np.column_stack([np.interp(t, t_fine, y_fine[:, j]) for j in range(y.shape[1])])
    return float(np.max(np.abs(y - ref)))


def bench_rollout(model: GMMDMP, demos, *, repeats: int, ref_substeps: int, quick: bool) -> dict:
    from movement_primitives.dmp import DMP
    from movement_primitives.dmp._dmp import DMP_STEP_FUNCTIONS

    duration = model.duration_
    dt = duration / (ROLLOUT_SAMPLES - 1)
    params = model.dmp_parameters
    start, goal = model.start_, model.goal_
    scale = np.where(model.unit_scaling_, 1.0, goal - start)
    out: dict = {"duration": duration, "dt": dt, "terminal_correction": bool(model.terminal_correction)}

    # ours
    traj = model.rollout(dt=dt)
    t = traj.t
    out["samples"] = int(t.size)
    out["ours"] = measure(lambda: model.rollout(dt=dt), repeats)
    fine = model.rollout(dt=dt / FINE)
    out["ours_err_vs_dt_over_10"] = coarse_error(t, traj.q, fine.t, fine.q)
    raw_model = copy.deepcopy(model)
    raw_model.terminal_correction = False       # eq. (4) alone, as integrate_reference solves it
    raw = raw_model.rollout(dt=dt)
    raw_fine = raw_model.rollout(dt=dt / FINE)
    out["ours_raw_err_vs_dt_over_10"] = coarse_error(t, raw.q, raw_fine.t, raw_fine.q)

    def forcing_fn(z):
        return model.forcing(z)[0]

    with Timer() as timer:
        q_ref, _ = integrate_reference(t, start, goal, duration, params, scale, forcing_fn,
                                       substeps=ref_substeps)
    out["rk4_reference"] = {"substeps": ref_substeps, "seconds": timer.seconds}
    out["ours_raw_err_vs_rk4_reference"] = float(np.max(np.abs(raw.q - q_ref)))
    out["terminal_correction_shift"] = float(np.max(np.abs(traj.q - raw.q)))

    # plain numpy Euler loop of eq. (4), forcing precomputed outside the timer
    z3 = phase(t, duration, params.alpha1)
    forcing = model.forcing(z3)[0]
    out["forcing_eval"] = measure(lambda: model.forcing(z3), repeats)
    out["numpy_euler"] = measure(lambda: numpy_euler(t, start, goal, duration, params, scale, forcing),
                                 repeats)
    q_euler = numpy_euler(t, start, goal, duration, params, scale, forcing)
    t_fine = np.linspace(0.0, duration, FINE * (t.size - 1) + 1)
    forcing_fine = model.forcing(phase(t_fine, duration, params.alpha1))[0]
    q_euler_fine = numpy_euler(t_fine, start, goal, duration, params, scale, forcing_fine)
    out["numpy_euler_err_vs_dt_over_10"] = coarse_error(t, q_euler, t_fine, q_euler_fine)
    out["numpy_euler_err_vs_rk4_reference"] = float(np.max(np.abs(q_euler - q_ref)))

    # movement_primitives: same gains as ours (alpha_y beta_y = l1, alpha_y = l2), mean demo
    y_demo = mean_demo(demos, ROLLOUT_SAMPLES)
    t_demo = np.linspace(0.0, duration, ROLLOUT_SAMPLES)
    alpha_y, beta_y = params.l2, params.l1 / params.l2
    int_dt_default = default_of(DMP.__init__, "int_dt")

    def make_dmp(step: float, int_dt: float):
        dmp = DMP(n_dims=model.n_dof_, execution_time=duration, dt=step, n_weights_per_dim=50,
                  int_dt=int_dt, alpha_y=alpha_y, beta_y=beta_y)
        dmp.imitate(t_demo, y_demo)
        return dmp

    order = ["rk4-cython", "euler-cython", "rk4", "euler"]
    available = [name for name in order if name in DMP_STEP_FUNCTIONS]
    if quick:
        cython = [name for name in available if name.endswith("cython")]
        available = cython or available[:1]
    dmp = make_dmp(dt, int_dt_default)
    mp: dict = {"alpha_y": alpha_y, "beta_y": beta_y, "n_weights_per_dim": 50, "int_dt": int_dt_default,
                "available": [n for n in order if n in DMP_STEP_FUNCTIONS], "step_functions": {}}
    outputs = {}
    for name in available:
        python_version = not name.endswith("cython")
        timing = measure(lambda name=name: dmp.open_loop(step_function=name),
                         max(3, repeats // 4) if python_version else repeats)
        t_mp, y_mp = dmp.open_loop(step_function=name)
        outputs[name] = y_mp
        entry = {**timing, "samples": int(t_mp.size)}
        if python_version and f"{name}-cython" in outputs:
            entry["max_abs_diff_vs_cython"] = float(np.max(np.abs(y_mp - outputs[f"{name}-cython"])))
        else:
            fine_dmp = make_dmp(dt / FINE, int_dt_default / FINE)
            t_f, y_f = fine_dmp.open_loop(step_function=name)
            entry["err_vs_dt_over_10"] = coarse_error(t_mp, y_mp, t_f, y_f)
        mp["step_functions"][name] = entry
    fastest = min(mp["step_functions"], key=lambda n: mp["step_functions"][n]["min"])
    mp["fastest"] = fastest
    out["movement_primitives"] = mp
    out["speedup_vs_mp"] = mp["step_functions"][fastest]["min"] / out["ours"]["min"]
    out["speedup_vs_numpy_euler"] = out["numpy_euler"]["min"] / out["ours"]["min"]
    return out


def report_rollout(res: dict) -> None:
    mp = res["movement_primitives"]
    ours = res["ours"]["min"]
    rows = [["ours GMMDMP.rollout (GMR + exact FOH integrator + terminal correction)",
             fmt_stat(res["ours"]), "1.00x", f"{res['ours_err_vs_dt_over_10']:.2e}"],
            ["numpy Euler loop of eq. (4), forcing precomputed", fmt_stat(res["numpy_euler"]),
             f"{res['numpy_euler']['min'] / ours:.2f}x", f"{res['numpy_euler_err_vs_dt_over_10']:.2e}"],
            ["  (+ forcing evaluation model.forcing, 1000 phases)", fmt_stat(res["forcing_eval"]),
             f"{(res['numpy_euler']['min'] + res['forcing_eval']['min']) / ours:.2f}x (sum)", ""]]
    for name, entry in mp["step_functions"].items():
        err = entry.get("err_vs_dt_over_10")
        acc = f"{err:.2e}" if err is not None else f"same as cython (|diff| {entry['max_abs_diff_vs_cython']:.0e})"
        rows.append([f"movement_primitives open_loop '{name}'" + (" [fastest]" if name == mp["fastest"] else ""),
                     fmt_stat(entry), f"{entry['min'] / ours:.2f}x", acc])
    print_table(f"[2] Rollout, {res['samples']} samples x 7 DOF, dt = {res['dt'] * 1e3:.3f} ms "
                "(min (median)); error = max |q - q(own 10x finer step)| [rad]",
                ["method", "time", "time / ours", "max abs err vs own fine step"], rows)
    met = res["speedup_vs_mp"] >= TARGET_ROLLOUT
    print(f"    speed-up vs movement_primitives ('{mp['fastest']}'): {res['speedup_vs_mp']:.1f}x "
          f"(target >= {TARGET_ROLLOUT:g}x: {'met' if met else 'NOT MET'}); vs numpy Euler "
          f"{res['speedup_vs_numpy_euler']:.1f}x")
    print(f"    ours, eq. (4) without terminal correction: err vs 10x finer step "
          f"{res['ours_raw_err_vs_dt_over_10']:.2e}; vs integrate_reference (RK4, "
          f"{res['rk4_reference']['substeps']} substeps, {res['rk4_reference']['seconds']:.1f} s) "
          f"{res['ours_raw_err_vs_rk4_reference']:.2e}")
    print(f"    numpy Euler vs integrate_reference: {res['numpy_euler_err_vs_rk4_reference']:.2e}; "
          f"terminal correction moves ours by up to {res['terminal_correction_shift']:.2e} rad (by design)")
    print(f"    movement_primitives: alpha_y={mp['alpha_y']:g}, beta_y={mp['beta_y']:g} (= our l2, l1/l2), "
          f"50 weights/DOF, imitate(mean demo), int_dt={mp['int_dt']:g}; fine reference = same DMP with "
          f"dt/10 and int_dt/10; step functions available: {mp['available']}")


# ----------------------------------------------------------------------------- benchmark 3
def bench_gmr(model: GMMDMP, u: np.ndarray, forcing: np.ndarray, *, repeats: int, number: int) -> dict:
    from gmr import GMM

    counts = list(model.n_components_)
    if MAX_K in counts:
        dof = counts.index(MAX_K)
        w, m, c = model.weights_[dof], model.means_[dof], model.covariances_[dof]
        source = f"GMMDMP DOF {dof} (K={MAX_K})"
    else:
        dof = 0
        mix = fit_gmm(np.column_stack([u, forcing[:, 0]]), MAX_K, rng=0)
        w, m, c = mix.weights, mix.means, mix.covariances
        source = f"fit_gmm(DOF 0, K={MAX_K})"
    xi = model.gmm_input(phase(np.linspace(0.0, model.duration_, ROLLOUT_SAMPLES),
                               model.duration_, model.alpha1))
    peer = GMM(n_components=MAX_K, priors=w, means=m, covariances=c)
    ours_mean, _ = our_gmr(xi, w, m, c)
    peer_mean = peer.predict(np.array([0]), xi[:, None]).ravel()
    out = {
        "mixture": source, "n_query": int(xi.size),
        "ours": measure(lambda: our_gmr(xi, w, m, c), repeats, number=number),
        "gmr": measure(lambda: peer.predict(np.array([0]), xi[:, None]), repeats, number=number),
        "max_abs_diff": float(np.max(np.abs(ours_mean - peer_mean))),
        "max_abs_value": float(np.max(np.abs(peer_mean))),
    }
    out["speedup"] = out["gmr"]["min"] / out["ours"]["min"]
    return out


def report_gmr(res: dict) -> None:
    rows = [["ours dmp_pipeline.gmr.gmr (mean + variance)", fmt_stat(res["ours"]), "1.00x"],
            ["gmr.GMM.predict (mean)", fmt_stat(res["gmr"]), f"{res['speedup']:.2f}x"]]
    print_table(f"[3] GMR at {res['n_query']} phases, {res['mixture']} (per call, min (median))",
                ["method", "time", "time / ours"], rows)
    print(f"    max |mean_ours - mean_gmr| = {res['max_abs_diff']:.2e} "
          f"(max |mean| = {res['max_abs_value']:.3g}, relative {res['max_abs_diff'] / res['max_abs_value']:.1e})")


# ----------------------------------------------------------------------------- profile
def profile_ours(u: np.ndarray, forcing: np.ndarray, model: GMMDMP, *, dofs: list[int],
                 top: int = 15) -> dict:
    """cProfile of our GMM+BIC sweep (fit_gmm_bic defaults and GMMDMP's tol) and of one rollout."""
    import cProfile
    import io
    import pstats

    model_tol = default_of(GMMDMP.__init__, "tol")
    dt = model.duration_ / (ROLLOUT_SAMPLES - 1)
    jobs = {
        f"fit_gmm_bic (default tol) over DOFs {dofs}":
            lambda: [fit_gmm_bic(np.column_stack([u, forcing[:, d]]), MAX_K, rng=d) for d in dofs],
        f"fit_gmm_bic (tol={model_tol:g}) over DOFs {dofs}":
            lambda: [fit_gmm_bic(np.column_stack([u, forcing[:, d]]), MAX_K, rng=d, tol=model_tol)
                     for d in dofs],
        "GMMDMP.rollout x 50": lambda: [model.rollout(dt=dt) for _ in range(50)],
    }
    out = {}
    for title, job in jobs.items():
        profiler = cProfile.Profile()
        profiler.enable()
        job()
        profiler.disable()
        buffer = io.StringIO()
        pstats.Stats(profiler, stream=buffer).sort_stats("tottime").print_stats(top)
        text = buffer.getvalue()
        body = text[text.find("   ncalls"):] if "   ncalls" in text else text
        total = pstats.Stats(profiler).total_tt
        print(f"\n[profile] {title}: {total:.3f} s under cProfile, top {top} by own time")
        print(body.rstrip())
        out[title] = {"total_seconds": total, "top": body}
    return out


# ----------------------------------------------------------------------------- main
def to_jsonable(value):
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


def run(args: argparse.Namespace) -> dict:
    wall = time.perf_counter()
    env = environment()
    env["limit_threads"] = args.limit_threads
    if args.quick:
        config = {"mode": "quick", "gmm_dofs": [0], "gmm_repeats": 1, "gmm_budget": 0.0, "fit_repeats": 1,
                  "rollout_repeats": 5, "ref_substeps": 1, "gmr_repeats": 10, "gmr_number": 1}
    else:
        config = {"mode": "full", "gmm_dofs": list(range(N_DOF)), "gmm_repeats": 2, "gmm_budget": 60.0,
                  "fit_repeats": 2, "rollout_repeats": 20, "ref_substeps": FINE, "gmr_repeats": 30,
                  "gmr_number": 1}
    print_environment(env)
    print(f"  mode           {config['mode']}; thread limit: "
          f"{args.limit_threads or 'none (inherited thread setup)'}")
    load = env["loadavg_start"]
    if load and env["cpu_count"] and load[0] > 0.25 * env["cpu_count"]:
        print(f"  WARNING        machine not idle (1-min loadavg {load[0]:.2f} on {env['cpu_count']} cores): "
              "peers that make many small multi-threaded BLAS calls (sklearn GaussianMixture, gmr) "
              "can be slowed ~10x; compare with --limit-threads 1")

    demos, u, forcing = gmm_data()
    gmm_res, model = bench_gmm(demos, u, forcing, dofs=config["gmm_dofs"], repeats=config["gmm_repeats"],
                               budget=config["gmm_budget"], fit_repeats=config["fit_repeats"])
    report_gmm(gmm_res)
    rollout_res = bench_rollout(model, demos, repeats=config["rollout_repeats"],
                                ref_substeps=config["ref_substeps"], quick=args.quick)
    report_rollout(rollout_res)
    gmr_res = bench_gmr(model, u, forcing, repeats=config["gmr_repeats"], number=config["gmr_number"])
    report_gmr(gmr_res)

    mp = rollout_res["movement_primitives"]
    mp_err = mp["step_functions"][mp["fastest"]]["err_vs_dt_over_10"]
    ours_err = rollout_res["ours_err_vs_dt_over_10"]

    def status(ok: bool) -> str:
        return "met" if ok else "NOT MET"

    summary = []
    for name in gmm_res["variants"]:
        label = name.replace("ours ", "")
        speedup = gmm_res["speedup_vs_sklearn"][name]
        pairs = gmm_res["pairs_ours_ge_sklearn"][name]
        summary.append([f"GMM+BIC sweep vs sklearn, {label}", f"{speedup:.2f}x", f">= {TARGET_GMM:g}x",
                        status(speedup >= TARGET_GMM)])
        summary.append([f"  mean LL/sample >= sklearn - {LL_SLACK:g}, {label}",
                        f"{pairs}/{gmm_res['pairs_total']} pairs", "all", status(pairs == gmm_res["pairs_total"])])
    summary += [
        [f"rollout vs movement_primitives '{mp['fastest']}'", f"{rollout_res['speedup_vs_mp']:.1f}x",
         f">= {TARGET_ROLLOUT:g}x", status(rollout_res["speedup_vs_mp"] >= TARGET_ROLLOUT)],
        ["  rollout error vs own 10x finer step (ours / mp)", f"{ours_err:.1e} / {mp_err:.1e} rad",
         "ours <= mp", status(ours_err <= mp_err)],
        ["rollout vs numpy Euler loop", f"{rollout_res['speedup_vs_numpy_euler']:.1f}x", "", ""],
        ["GMR vs gmr.GMM.predict", f"{gmr_res['speedup']:.1f}x", "", ""],
        ["  GMR max abs difference", f"{gmr_res['max_abs_diff']:.1e}", "", ""],
    ]
    print_table(f"Summary ({config['mode']} mode; ratios = peer time / our time, from the minima)",
                ["comparison", "ours", "target", "status"], summary)

    profile = None
    if args.profile:
        profile = profile_ours(u, forcing, model, dofs=config["gmm_dofs"])
    env["loadavg_end"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    env["wall_seconds"] = time.perf_counter() - wall
    print(f"\nloadavg at end {env['loadavg_end']}; total wall time {env['wall_seconds']:.1f} s")
    targets = {"gmm_speedup": TARGET_GMM, "rollout_speedup": TARGET_ROLLOUT, "ll_slack": LL_SLACK}
    return {"environment": env, "config": config, "gmm": gmm_res, "rollout": rollout_res,
            "gmr": gmr_res, "profile": profile, "targets": targets}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smoke mode: 1 repeat, DOF 0 only in the GMM sweep, fewer rollout repeats")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON to FILE")
    parser.add_argument("--profile", action="store_true",
                        help="also print cProfile top entries of our GMM sweep and rollout")
    parser.add_argument("--limit-threads", type=int, metavar="N", default=None,
                        help="cap BLAS/OpenMP thread pools at N with threadpoolctl for the whole run "
                             "(environment variables are not touched); default: inherited setup")
    args = parser.parse_args(argv)
    if args.limit_threads is not None:
        from threadpoolctl import threadpool_limits
        with threadpool_limits(limits=args.limit_threads):
            payload = run(args)
    else:
        payload = run(args)
    if args.json:
        Path(args.json).write_text(json.dumps(to_jsonable(payload), indent=1) + "\n")
        print(f"results written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
