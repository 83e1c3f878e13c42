"""Compiled (numba) kernels of the fast path: one call per control step.

Why compiled: after the separable and pending-update organisation of :mod:`.rbf`, a numpy
step spends most of its time in the overhead of ~50 small numpy calls and per-joint Python
loops; one fused compiled call removes it, leaving mainly the four weight-block products (the
memory-bound floor) and the amortised flush (times: ``benchmarks/README.md``).

:func:`kernel_py`, compiled once per weight dtype by :func:`kernel`, does in its ``STEP``
mode everything a step needs: observation checks (sizes, NaN/inf, the time step), the
control law (eqs. 30-37), the four RBF estimates of eq. (41) with their pending-update kernel
sums, the torque (eq. 36) with clipping and the anti-windup hold, and the bookkeeping of the
update law (eq. 48). Its ``FLUSH`` mode adds the pending updates to the weights. Its other
modes serve :class:`.rbf.FastDynamicsNetworks` (``estimate``, ``update``, the flush
coefficients), so the estimate code is compiled only once per dtype. The plain
implementation uses :func:`law_step` and :func:`finish_step` around its numpy networks.

No BLAS: the products with the weights (a matrix-vector product per block and step, a
matrix product per block and flush) are explicit loops (:func:`_products`,
:func:`_add_pending`), single-threaded, so a step's speed and result do not depend on a BLAS
library or its thread pool. With the BLAS products and OpenBLAS's default pool (2 threads on
the 2-core benchmark machine) a flush took 3-22 ms instead of 0.5-1 ms on one thread, and the
README's loop ran 5,200 steps/s with the other core busy (12,600-12,800 with
``OPENBLAS_NUM_THREADS=1``). Limiting the pool with threadpoolctl around the flush alone
(17 us per limit) gave 12,200, but left each step's gemv, and its rounding, to the pool; the
loops give 12,800-13,500 whatever the pool (``benchmarks/README.md``). Their cost: the
products run at the speed of OpenBLAS's single thread in float32 (the memory-bound floor;
float64 ~14 % slower), the flush ~30 % slower than its sgemm (16 against 12.6 us per step,
amortised).

State lives in a few flat arrays so that a call has few arguments (numba's dispatch cost
grows with their number, ~0.1 us each):

* controller, built by :class:`.controller.AdaptiveNeuralController`: ``cf`` float64
  ``(CF_ROWS, n)`` (per-joint constants and the step's outputs, rows ``CF_*``), ``cs``
  float64 scalars (``CS_*``), ``ci`` int64 counters and flags (``CI_*``, then the per-joint
  violation and clipping counts);
* networks, built by :class:`.rbf.FastDynamicsNetworks`: the weights ``V`` (one flat buffer,
  block ``b`` a C-ordered ``(w_b, N)`` array at ``ni[NI_VOFF + b]``: one row per weight
  column, so both products run along rows of ``N`` weights), the activations of the pending
  steps ``P`` ``(4, K, N)``, the flush coefficients ``B``, a float64 buffer ``nf`` holding
  named arrays (``F_*``, see :func:`nf_shapes` and :func:`_arrays`) and int64 sizes and
  counters ``ni`` (``NI_*``).

Floating point: a fixed order everywhere, so runs are bit-identical. The per-step dot
products (:func:`_dots`) are compiled with numba's ``fastmath={"reassoc", "contract"}``: LLVM
sums each in SIMD lanes with fused multiply-adds, in an order fixed when it compiles (the
BLAS gemv they replace did the same); as one serial chain of additions block 0's products
took 97 us instead of 18. The flush (:func:`_add_pending`) uses fused multiply-adds
(``contract``) without reassociation; everything else is plain IEEE arithmetic.

Compile time (``cache=True``, so once per machine and source version): ~12-14 s for the first
weight dtype on the 2-core VM (more when it is loaded), ~6.5 s for the second; loading the
cached kernel takes ~0.3 s (see ``benchmarks/bench_control.py``).
"""
from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit, types

#: Helpers called only from compiled code: no CPython wrapper to compile.
_internal = njit(cache=True, no_cpython_wrapper=True)
#: The same for the dot products of :func:`_dots`: sums in SIMD lanes with fused multiply-adds
#: (see the module docstring).
_vectorised = njit(cache=True, no_cpython_wrapper=True, fastmath={"reassoc", "contract"})
#: The same for the flush (:func:`_add_pending`): fused multiply-adds, no reassociation.
_fused = njit(cache=True, no_cpython_wrapper=True, fastmath={"contract"})

# ---- controller: rows of cf (each (n,))
#: (CF_LEARN: per-joint learning factors Lambda, 1 by default; CF_EVL: Lambda e_v, the error eq. (48)
#: learns from; see :class:`.rbf.NetworkConfig` ``joint_scale``)
CF_LO, CF_HI, CF_ZLOW, CF_ZHIGH, CF_K1, CF_K2, CF_KB, CF_LIMIT, CF_LEARN = 0, 1, 2, 3, 4, 5, 6, 7, 8
CF_E, CF_PHI, CF_VD, CF_VDD, CF_EV, CF_FEEDBACK, CF_RAW, CF_TORQUE, CF_COMP = 9, 10, 11, 12, 13, 14, 15, 16, 17
CF_EVL = CF_COMP + 4
CF_ROWS = CF_COMP + 5
# ---- controller: cs scalars
CS_T0, CS_TPREV, CS_DT, CS_DELTA0, CS_DELTAINF, CS_A, CS_TIME, CS_DELTA = range(8)
CS_SIZE = 8
# ---- controller: ci counters and flags, then violations (n) and clipped torques (n) per joint
CI_STEPS, CI_HELD, CI_VIOLATIONS, CI_LEARNING, CI_ANTIWINDUP, CI_HASPREV = range(6)
CI_HEADER = 6

# ---- modes of kernel_py
STEP, ESTIMATE, UPDATE, FLUSH, COEFFICIENTS = range(5)
# ---- step status (>= 0: success; FULL: the networks' pending buffer is full, flush it)
OK, FULL = 0, 1
ERR_SHAPE = -1            # -1 - row: observation row (OBS_KEYS order) of the wrong size
ERR_TIME_SHAPE = -6
ERR_TIME_NONFINITE = -7
ERR_NONFINITE = -8        # -8 - row: NaN or inf in that row
ERR_BACKWARDS = -13
ERR_DT = -14

# ---- networks: ni entries
NI_N, NI_NODES, NI_SPLIT, NI_N1, NI_N2, NI_NN, NI_K, NI_PENDING, NI_READY = range(9)
NI_W = 9                  # 4 block widths
NI_VOFF = 13              # 4 offsets of the blocks in V
NI_YOFF = 17              # 4 offsets of the blocks' products in the product vector
NI_YSIZE = 21             # length of the product vector (sum of the widths)
NI_F = 22                 # offsets of the named float64 arrays in nf (F_* order)
# ---- networks: named arrays in nf
(F_MID, F_CHI, F_UNIT, F_ALPHA, F_BETA, F_GAIN, F_G, F_CT, F_X, F_TAB, F_FAC, F_TT, F_UT, F_E, F_R,
 F_DOTS) = range(16)
NI_SIZE = NI_F + 16


def nf_shapes(n: int, nodes: int, n12: int, K: int) -> tuple[tuple[int, ...], ...]:
    """Shapes of the named arrays of ``nf`` in ``F_*`` order: network centres ``mid`` and widths
    ``chi`` per block, unit centres, decay factors ``alpha``, ``beta = 1 - dt Gamma rho``, gains
    ``dt Gamma``, centre activations ``g``, this step's sub-grid coefficients ``ct``, inputs ``X``,
    group tables ``tab``, factors ``fac``, the pending steps' tables ``Tt`` and multipliers ``Ut``
    (tau last), velocity errors ``E``, coefficients ``R`` and the kernel-sum scratch ``dots``."""
    return ((4, n), (4, n), (nodes,), (4,), (4,), (4,), (4,), (4, 4), (4, n), (4, n12), (n, nodes),
            (4, n12, K), (2, n, K), (K, n), (K, 4, 4), (10, K))


# ----------------------------------------------------------------------------------------------
# control law (eqs. 30-37)
# ----------------------------------------------------------------------------------------------

@_internal
def _finite(x):
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return False
    return True


@_internal
def _law(q, qd, q_ref, qd_ref, qdd_ref, time, cf, cs, ci):
    """Checks, then eqs. (30)-(37) per joint into the rows of ``cf``. Returns 1 if an error is
    outside the envelope (eq. 35 broken), 0 if not, or a negative ``ERR_*`` (nothing changed)."""
    n = cf.shape[1]
    if q.size != n:
        return ERR_SHAPE
    if qd.size != n:
        return ERR_SHAPE - 1
    if q_ref.size != n:
        return ERR_SHAPE - 2
    if qd_ref.size != n:
        return ERR_SHAPE - 3
    if qdd_ref.size != n:
        return ERR_SHAPE - 4
    if time.size != 1:
        return ERR_TIME_SHAPE
    t = time[0]
    if not math.isfinite(t):
        return ERR_TIME_NONFINITE
    if not _finite(q):
        return ERR_NONFINITE
    if not _finite(qd):
        return ERR_NONFINITE - 1
    if not _finite(q_ref):
        return ERR_NONFINITE - 2
    if not _finite(qd_ref):
        return ERR_NONFINITE - 3
    if not _finite(qdd_ref):
        return ERR_NONFINITE - 4
    if ci[CI_HASPREV]:
        prev = cs[CS_TPREV]
        if t < prev:
            return ERR_BACKWARDS
        dt = cs[CS_DT]
        if abs((t - prev) - dt) > 1e-6 * dt + 1e-12:
            return ERR_DT
    cs[CS_TPREV] = t
    ci[CI_HASPREV] = 1
    # envelope (eq. 30) and its derivatives at the time since the episode's first step
    elapsed = t - cs[CS_T0]
    decay = (cs[CS_DELTA0] - cs[CS_DELTAINF]) * math.exp(-cs[CS_A] * elapsed)
    delta = decay + cs[CS_DELTAINF]
    delta_dot = -cs[CS_A] * decay
    delta_ddot = cs[CS_A] * cs[CS_A] * decay
    cs[CS_TIME] = elapsed
    cs[CS_DELTA] = delta
    inv_delta = 1.0 / delta
    ratio = delta_dot * inv_delta                                  # delta_dot / delta
    curvature = (delta_ddot * delta - delta_dot * delta_dot) * inv_delta * inv_delta
    violated = 0
    for i in range(n):
        lo, hi = cf[CF_LO, i], cf[CF_HI, i]
        z_low, z_high = cf[CF_ZLOW, i], cf[CF_ZHIGH, i]
        k1, k2 = cf[CF_K1, i], cf[CF_K2, i]
        barrier = cf[CF_KB, i] * inv_delta                         # k_b,i / delta
        err = q[i] - q_ref[i]
        err_dot = qd[i] - qd_ref[i]
        z = err * inv_delta                                        # e / delta
        held = False
        if z >= z_high or z <= z_low:                              # safety clamp (transform.clamp_ratio)
            if z >= hi or z <= -lo:
                violated = 1
                ci[CI_HEADER + i] += 1
            z = z_high if z >= z_high else z_low
            held = True
        a_side = z + lo
        b_side = hi - z
        phi = math.log(a_side / b_side)                            # eq. (34)
        l_prime = 1.0 / a_side + 1.0 / b_side                      # L_i'(H_i(phi_i)), eq. (37)
        v = qd_ref[i] + ratio * err - k1 * delta * phi             # eq. (33)
        phi_dot = 0.0 if held else l_prime * (err_dot - ratio * err) * inv_delta
        v_dot = (qdd_ref[i] - k1 * (delta_dot * phi + delta * phi_dot)
                 + curvature * err + ratio * err_dot)              # d/dt of eq. (33)
        ev = qd[i] - v
        cf[CF_E, i] = err
        cf[CF_PHI, i] = phi
        cf[CF_VD, i] = v
        cf[CF_VDD, i] = v_dot
        cf[CF_EV, i] = ev
        cf[CF_EVL, i] = ev * cf[CF_LEARN, i]
        cf[CF_FEEDBACK, i] = -k2 * ev - barrier * l_prime * phi    # eq. (36) without the NN terms
    return violated


@_internal
def _finish(cf, ci, violated, with_nn):
    """Torque of eq. (36) (feedback + the compensation rows if ``with_nn``), clipped to the
    limits; counters. Returns True if the weights are to be updated this step."""
    n = cf.shape[1]
    saturated = False
    for i in range(n):
        if with_nn:
            raw = cf[CF_FEEDBACK, i] + (((cf[CF_COMP, i] + cf[CF_COMP + 1, i]) + cf[CF_COMP + 2, i])
                                        + cf[CF_COMP + 3, i])
        else:
            raw = cf[CF_FEEDBACK, i]
        cf[CF_RAW, i] = raw
        limit = cf[CF_LIMIT, i]
        if raw > limit or raw < -limit:                            # clip to the effort limit
            cf[CF_TORQUE, i] = limit if raw > 0 else -limit
            ci[CI_HEADER + n + i] += 1
            saturated = True
        else:
            cf[CF_TORQUE, i] = raw
    update = False
    if ci[CI_LEARNING]:
        if ci[CI_ANTIWINDUP] and (saturated or violated):
            ci[CI_HELD] += 1                                       # weights held this step
        else:
            update = True
    ci[CI_STEPS] += 1
    if violated:
        ci[CI_VIOLATIONS] += 1
    return update


@njit(cache=True)
def law_step(q, qd, q_ref, qd_ref, qdd_ref, time, cf, cs, ci):
    """:func:`_law` alone (the plain implementation: its networks run in numpy in between)."""
    return _law(q, qd, q_ref, qd_ref, qdd_ref, time, cf, cs, ci)


@njit(cache=True)
def finish_step(cf, ci, violated, with_nn):
    """:func:`_finish` alone (the plain implementation)."""
    return _finish(cf, ci, violated, with_nn)


# ----------------------------------------------------------------------------------------------
# RBF networks (eqs. 28, 41, 48)
# ----------------------------------------------------------------------------------------------

@_internal
def _arrays(nf, ni):
    """The named arrays of ``nf`` (``F_*`` order, shapes of :func:`nf_shapes`) as views."""
    n, nodes, K = ni[NI_N], ni[NI_NODES], ni[NI_K]
    n12 = ni[NI_N1] + ni[NI_N2]
    o = ni[NI_F:NI_F + 16]
    return (nf[o[F_MID]:o[F_MID] + 4 * n].reshape((4, n)),
            nf[o[F_CHI]:o[F_CHI] + 4 * n].reshape((4, n)),
            nf[o[F_UNIT]:o[F_UNIT] + nodes],
            nf[o[F_ALPHA]:o[F_ALPHA] + 4],
            nf[o[F_BETA]:o[F_BETA] + 4],
            nf[o[F_GAIN]:o[F_GAIN] + 4],
            nf[o[F_G]:o[F_G] + 4],
            nf[o[F_CT]:o[F_CT] + 16].reshape((4, 4)),
            nf[o[F_X]:o[F_X] + 4 * n].reshape((4, n)),
            nf[o[F_TAB]:o[F_TAB] + 4 * n12].reshape((4, n12)),
            nf[o[F_FAC]:o[F_FAC] + n * nodes].reshape((n, nodes)),
            nf[o[F_TT]:o[F_TT] + 4 * n12 * K].reshape((4, n12, K)),
            nf[o[F_UT]:o[F_UT] + 2 * n * K].reshape((2, n, K)),
            nf[o[F_E]:o[F_E] + K * n].reshape((K, n)),
            nf[o[F_R]:o[F_R] + K * 16].reshape((K, 4, 4)),
            nf[o[F_DOTS]:o[F_DOTS] + 10 * K].reshape((10, K)))


@_internal
def _block(V, ni, b):
    """Weights of block ``b``, ``(w, N)``: row ``c`` holds weight column ``c`` of the block."""
    N, w, start = ni[NI_NN], ni[NI_W + b], ni[NI_VOFF + b]
    return V[start:start + N * w].reshape((w, N))


@_vectorised
def _dots(W, p, y):
    """``y = W p`` for ``W`` (w, N), ``p`` (N,): one dot product per row, summed in SIMD lanes
    (``reassoc``) with fused multiply-adds (``contract``), in the weights' dtype (as BLAS gemv)."""
    N = p.size
    for c in range(W.shape[0]):
        row = W[c]
        y[c] = 0.0
        s = y[c]                                                   # zero of the weights' dtype
        for j in range(N):
            s += row[j] * p[j]
        y[c] = s


@_internal
def _products(V, P, ni, k, y):
    """The four blocks' products with this step's activations, ``y_b = V_b P[b, k]`` (eq. 41
    before the readout), into the product vector ``y`` (block ``b`` at ``ni[NI_YOFF + b]``)."""
    for b in range(4):
        start = ni[NI_YOFF + b]
        _dots(_block(V, ni, b), P[b, k], y[start:start + ni[NI_W + b]])


@_internal
def _tables(fac, out):
    """Outer product of the rows of ``fac`` (one row of factors per dimension) into ``out``,
    the first dimension varying slowest (the order of GridSpec.centres)."""
    nodes = fac.shape[1]
    out[0] = 1.0
    size = 1
    for d in range(fac.shape[0]):
        for i in range(size - 1, -1, -1):                         # in place, from the end
            v = out[i]
            for j in range(nodes - 1, -1, -1):
                out[i * nodes + j] = v * fac[d, j]
        size *= nodes


@_internal
def _table_dots(Tt, tab, k, out):
    """``out[tau] += sum_i Tt[i, tau] tab[i]`` for ``tau < k``: loops over ``tau`` innermost
    (vectorised), four table entries per pass."""
    i = 0
    count = tab.size
    while i + 4 <= count:
        v0, v1, v2, v3 = tab[i], tab[i + 1], tab[i + 2], tab[i + 3]
        r0, r1, r2, r3 = Tt[i], Tt[i + 1], Tt[i + 2], Tt[i + 3]
        for tau in range(k):
            out[tau] += (r0[tau] * v0 + r1[tau] * v1) + (r2[tau] * v2 + r3[tau] * v3)
        i += 4
    while i < count:
        v0, r0 = tab[i], Tt[i]
        for tau in range(k):
            out[tau] += r0[tau] * v0
        i += 1


@_internal
def _estimate(V, P, nf, ni, out):
    """Rows ``M-hat v_d_dot, C-hat v_d, G-hat, r-hat`` of eq. (41) into ``out`` (4, n) for the
    inputs in the ``X`` array of ``nf`` (rows theta, theta_dot, v_d, v_d_dot)."""
    n, nodes, split, n1, n2 = ni[NI_N], ni[NI_NODES], ni[NI_SPLIT], ni[NI_N1], ni[NI_N2]
    k = ni[NI_PENDING]
    n12 = n1 + n2
    mid, chi, unit, alpha, _, _, g, ct, X, tab, fac, Tt, Ut, E, R, dots = _arrays(nf, ni)
    # separable activations (eq. 28): per block, factors exp(-((x_d - c_dj) / chi_d)^2), the two
    # groups' tables (outer products over their dimensions) and the centre activation g_b
    for b in range(4):
        s = 0.0
        for d in range(n):
            z = (X[b, d] - mid[b, d]) / chi[b, d]
            s += z * z
            for j in range(nodes):
                u = z - unit[j]
                fac[d, j] = math.exp(-(u * u))
        g[b] = math.exp(-s)
        _tables(fac[:split], tab[b, :n1])
        _tables(fac[split:], tab[b, n1:])
        p = P[b, k]                                                # this step's activations, kept for the flush
        for i in range(n1):
            t1 = tab[b, i]
            base = i * n2
            for j in range(n2):
                p[base + j] = t1 * tab[b, n1 + j]
    # the four blocks' products with the weights
    y = np.empty(ni[NI_YSIZE], dtype=V.dtype)
    _products(V, P, ni, k, y)
    # sub-grid coefficients of this step: C on blocks 0, 1 and r on 0-3 see the other blocks' centres
    g0, g1, g2, g3 = g[0], g[1], g[2], g[3]
    g23, g01 = g2 * g3, g0 * g1
    c_r0, c_r1, c_r2, c_r3 = g1 * g23, g0 * g23, g01 * g3, g01 * g2
    ct[:, :] = 0.0
    ct[0, 0] = 1.0
    ct[1, 0], ct[1, 1] = g1, g0
    ct[2, 0] = 1.0
    ct[3, 0], ct[3, 1], ct[3, 2], ct[3, 3] = c_r0, c_r1, c_r2, c_r3
    # readout (float64): the weights are alpha V (decay factors alpha)
    aM, aC, aG, ar = alpha[0], alpha[1], alpha[2], alpha[3]
    vd, vdd = X[2], X[3]
    o0, o1, o2 = ni[NI_YOFF], ni[NI_YOFF + 1], ni[NI_YOFF + 2]
    o3 = ni[NI_YOFF + 3]
    nn = n * n
    cC0, cC1 = aC * g1, aC * g0
    for i in range(n):
        sM = 0.0
        sC = 0.0
        for j in range(n):
            sM += (vdd[j] * aM) * y[o0 + j * n + i]                    # block 0, segment M
            sC += (vd[j] * cC0) * y[o0 + nn + j * n + i]               # block 0, segment C
        for j in range(n):
            sC += (vd[j] * cC1) * y[o1 + n + j * n + i]                # block 1, segment C
        out[0, i] = sM
        out[1, i] = sC
        out[2, i] = aG * y[o0 + 2 * nn + i]                            # block 0, segment G
        out[3, i] = (((ar * c_r0) * y[o0 + 2 * nn + n + i] + (ar * c_r1) * y[o1 + i])
                     + (ar * c_r2) * y[o2 + i]) + (ar * c_r3) * y[o3 + i]   # r on blocks 0-3
    # pending rank-1 updates: W_t^T phi_t gains alpha_t sum_tau (phi_tau . phi_t) R_tau e_tau with, per
    # network, phi_tau . phi_t = (u_tau . u_t) sum_b c_tau[b] c_t[b] (T1_tau . T1_t)(T2_tau . T2_t)
    if k > 0:
        for r in range(10):
            for tau in range(k):
                dots[r, tau] = 0.0
        for b in range(4):
            _table_dots(Tt[b, :n1], tab[b, :n1], k, dots[b])
            _table_dots(Tt[b, n1:], tab[b, n1:], k, dots[4 + b])
        for j in range(n):
            a, c = vdd[j], vd[j]
            for tau in range(k):
                dots[8, tau] += Ut[0, j, tau] * a
                dots[9, tau] += Ut[1, j, tau] * c
        for tau in range(k):
            kb0 = dots[0, tau] * dots[4, tau]
            kb1 = dots[1, tau] * dots[5, tau]
            kb2 = dots[2, tau] * dots[6, tau]
            kb3 = dots[3, tau] * dots[7, tau]
            wM = aM * dots[8, tau] * (R[tau, 0, 0] * kb0)
            wC = aC * dots[9, tau] * (R[tau, 1, 0] * g1 * kb0 + R[tau, 1, 1] * g0 * kb1)
            wG = aG * (R[tau, 2, 0] * kb0)
            wr = ar * (((R[tau, 3, 0] * c_r0 * kb0 + R[tau, 3, 1] * c_r1 * kb1) + R[tau, 3, 2] * c_r2 * kb2)
                       + R[tau, 3, 3] * c_r3 * kb3)
            for i in range(n):
                e = E[tau, i]
                out[0, i] += wM * e
                out[1, i] += wC * e
                out[2, i] += wG * e
                out[3, i] += wr * e
    # keep this step's tables and multipliers for the kernel sums of later steps
    for b in range(4):
        for i in range(n12):
            Tt[b, i, k] = tab[b, i]
    for j in range(n):
        Ut[0, j, k] = vdd[j]
        Ut[1, j, k] = vd[j]
    ni[NI_READY] = 1


@_internal
def _update(nf, ni, e_v):
    """Eq. (48) for the step of the last estimate: records ``e_v`` and the step's coefficients
    (the rank-1 update stays pending) and the decay. Returns True when the pending buffer is full."""
    k, K = ni[NI_PENDING], ni[NI_K]
    n = ni[NI_N]
    _, _, _, alpha, beta, gain, _, ct, _, _, _, _, _, E, R, _ = _arrays(nf, ni)
    for i in range(n):
        E[k, i] = e_v[i]
    for net in range(4):
        alpha[net] *= beta[net]                                    # W = alpha V: the rho term of eq. (48)
        coef = -gain[net] / alpha[net]                             # -dt Gamma / alpha_{t+1}
        for b in range(4):
            R[k, net, b] = coef * ct[net, b]
    ni[NI_PENDING] = k + 1
    ni[NI_READY] = 0
    return k + 1 == K


@_internal
def _pending_coefficients(nf, ni, out):
    """Coefficient rows of the pending rank-1 updates, block by block (``out`` flat, block ``b``
    a ``(k, w_b)`` array at ``k`` times the sum of the widths before it)::

        V_b <- V_b + P_b[:k]^T B_b,   B_b[tau] = R_tau[net, b] (u_tau kron e_tau) per network segment
    """
    k, n = ni[NI_PENDING], ni[NI_N]
    _, _, _, _, _, _, _, _, _, _, _, _, Ut, E, R, _ = _arrays(nf, ni)
    nn = n * n
    start = 0
    for b in range(4):
        w = ni[NI_W + b]
        B = out[start:start + k * w].reshape((k, w))
        start += k * w
        for tau in range(k):
            if b == 0:                                             # M, C, G, r
                rM, rC, rG, rr = R[tau, 0, 0], R[tau, 1, 0], R[tau, 2, 0], R[tau, 3, 0]
                for j in range(n):
                    uM, uC = Ut[0, j, tau], Ut[1, j, tau]
                    for i in range(n):
                        e = E[tau, i]
                        B[tau, j * n + i] = rM * (uM * e)
                        B[tau, nn + j * n + i] = rC * (uC * e)
                for i in range(n):
                    B[tau, 2 * nn + i] = rG * E[tau, i]
                    B[tau, 2 * nn + n + i] = rr * E[tau, i]
            elif b == 1:                                           # r, C
                rr, rC = R[tau, 3, 1], R[tau, 1, 1]
                for i in range(n):
                    B[tau, i] = rr * E[tau, i]
                for j in range(n):
                    uC = Ut[1, j, tau]
                    for i in range(n):
                        B[tau, n + j * n + i] = rC * (uC * E[tau, i])
            else:                                                  # r
                rr = R[tau, 3, b]
                for i in range(n):
                    B[tau, i] = rr * E[tau, i]


@_fused
def _add_pending(V, P, ni, B):
    """The flush: ``V_b <- V_b + B_b^T P_b[:k]`` for every block (``V_b`` stored ``(w_b, N)``)
    with the coefficients ``B`` of :func:`_pending_coefficients`, then no update is pending.

    Register blocking by hand: two weight rows and four pending steps per pass along the rows,
    so that each loaded activation serves two rows and each weight is loaded and stored once
    per four steps. The inner loop runs in SIMD lanes over the weights without reassociation
    (each weight is its own sum, in the order tau = 0, 1, ...), each term a fused multiply-add
    (``contract``: 13 % faster than a multiply and an add). ~22-30 GMAC/s in float32 on the
    benchmark machine, against ~37 for OpenBLAS's sgemm on one thread (measured alternatives:
    three rows per pass was 12 % faster, ~2 us per step, not worth a third remainder case;
    eight steps or four rows per pass were slower: too few registers).
    """
    k = ni[NI_PENDING]
    start = 0
    for b in range(4):
        w = ni[NI_W + b]
        Bb = B[start:start + k * w].reshape((k, w))
        Vb = _block(V, ni, b)
        Pb = P[b]
        N = Vb.shape[1]
        c = 0
        while c < w:
            pair = c + 1 < w
            v0 = Vb[c]
            v1 = Vb[c + 1] if pair else Vb[c]
            tau = 0
            while tau + 4 <= k:
                p0, p1, p2, p3 = Pb[tau], Pb[tau + 1], Pb[tau + 2], Pb[tau + 3]
                s00, s01, s02, s03 = Bb[tau, c], Bb[tau + 1, c], Bb[tau + 2, c], Bb[tau + 3, c]
                if pair:
                    d = c + 1
                    s10, s11, s12, s13 = Bb[tau, d], Bb[tau + 1, d], Bb[tau + 2, d], Bb[tau + 3, d]
                    for j in range(N):
                        a0, a1, a2, a3 = p0[j], p1[j], p2[j], p3[j]
                        v0[j] = (((v0[j] + s00 * a0) + s01 * a1) + s02 * a2) + s03 * a3
                        v1[j] = (((v1[j] + s10 * a0) + s11 * a1) + s12 * a2) + s13 * a3
                else:
                    for j in range(N):
                        v0[j] = (((v0[j] + s00 * p0[j]) + s01 * p1[j]) + s02 * p2[j]) + s03 * p3[j]
                tau += 4
            while tau < k:
                p0 = Pb[tau]
                s00 = Bb[tau, c]
                if pair:
                    s10 = Bb[tau, c + 1]
                    for j in range(N):
                        a0 = p0[j]
                        v0[j] += s00 * a0
                        v1[j] += s10 * a0
                else:
                    for j in range(N):
                        v0[j] += s00 * p0[j]
                tau += 1
            c += 2
        start += k * w
    ni[NI_PENDING] = 0


def kernel_py(mode, x0, x1, x2, x3, x4, time, cf, cs, ci, V, P, nf, ni, B):
    """The compiled entry point of the fast path (one per weight dtype, see :func:`kernel`).

    ``mode``:

    * ``STEP``: one control step on the observation rows ``x0..x4`` (qpos, qvel, q_ref, qd_ref,
      qdd_ref) and ``time``. Returns ``OK``, ``FULL`` (the caller then flushes the networks'
      pending updates) or a negative ``ERR_*`` (nothing changed).
    * ``ESTIMATE``: the estimates for theta, theta_dot, v_d, v_d_dot = ``x0..x3`` into
      ``cf[CF_COMP:CF_COMP + 4]`` (:meth:`.rbf.FastDynamicsNetworks.estimate`).
    * ``UPDATE``: eq. (48) with ``e_v = x0``; ``FULL`` when the pending buffer is full.
    * ``FLUSH``: the pending coefficients into ``B``, their updates added to the weights
      (:func:`_add_pending`); no update is pending afterwards (the caller renormalises).
    * ``COEFFICIENTS``: the pending coefficients into ``B`` only.
    """
    # (one call site per helper: each is inlined once)
    if mode == COEFFICIENTS or mode == FLUSH:
        _pending_coefficients(nf, ni, B)
        if mode == FLUSH:
            _add_pending(V, P, ni, B)
        return OK
    violated = 0
    with_nn = mode == ESTIMATE
    if mode == STEP:
        violated = _law(x0, x1, x2, x3, x4, time, cf, cs, ci)
        if violated < 0:
            return violated
        with_nn = ci[CI_LEARNING] != 0
    if with_nn:
        X = _arrays(nf, ni)[F_X]
        X[0] = x0
        X[1] = x1
        X[2] = cf[CF_VD] if mode == STEP else x2
        X[3] = cf[CF_VDD] if mode == STEP else x3
        _estimate(V, P, nf, ni, cf[CF_COMP:CF_COMP + 4])
        if mode == ESTIMATE:
            return OK
    update = mode == UPDATE
    if mode == STEP:
        update = _finish(cf, ci, violated, with_nn)
        if not update:
            ni[NI_READY] = 0
    if update and _update(nf, ni, cf[CF_EVL] if mode == STEP else x0):
        return FULL
    return OK


@functools.cache
def kernel(weight_dtype: str):
    """:func:`kernel_py` compiled for one weight dtype ("float32" or "float64").

    One entry point for everything, so that the (slow) compilation of the estimates happens
    once per dtype. The signature is explicit (float64 C-contiguous arrays), so other argument
    types raise ``TypeError`` instead of compiling a new specialisation: the controller then
    takes its checked path. Built on first use and cached on disk (``cache=True``).
    """
    w = types.float32 if weight_dtype == "float32" else types.float64
    vec = types.float64[::1]
    signature = types.int64(types.int64, vec, vec, vec, vec, vec, vec, types.float64[:, ::1], vec,
                            types.int64[::1], w[::1], w[:, :, ::1], vec, types.int64[::1], w[::1])
    return njit(signature, cache=True)(kernel_py)
