"""Compiled (numba) inner loops of :mod:`.gmm`: Lloyd's k-means and one EM pass.

Why compiled: at the sizes of a DMP forcing fit (N ~ 5,000 samples of 2-D data, K <= 30),
a numpy EM iteration spent about 130 us in the overhead of ~40 small array calls and in
extra passes over the data (each sample's normaliser, its log, the features divided by it, a
float64 copy of the densities for the M-step product), on top of the ~17 us per component
of the matrix product and the exponentials; k-means spent 27 % of a BIC sweep. Here each
pass over the data is one loop. The exponentials stay in numpy (its float32 ``exp`` is SIMD,
2x faster than a compiled scalar loop), as does the E-step's matrix product (BLAS).

No fastmath: every operation is IEEE and in a fixed order, so fits are bit-identical from
run to run. ``cache=True``: compiled once per machine and source version (~2-4 s).
"""
from __future__ import annotations

import math

import numba
import numpy as np

UNDERFLOW = 1e-30   # a float32 normaliser below this is recomputed in float64 (em_pass)
_LOG_2PI = math.log(2.0 * math.pi)


@numba.njit(cache=True)
def kmeans_plus_plus(x0: np.ndarray, x1: np.ndarray, first: int, uniforms: np.ndarray,
                     centres: np.ndarray) -> None:
    """Greedy k-means++ seeding into ``centres`` (K, 2), as scikit-learn seeds.

    ``first``: index of the first centre; ``uniforms`` (K - 1, trials) in [0, 1): the draws
    that pick each later centre's candidates with probability proportional to the squared
    distance to the closest centre so far; the candidate that most reduces the total
    squared distance is kept. If every point already sits on a centre the next centre is
    the point at ``uniforms[k - 1, 0] * N``.
    """
    n = x0.size
    n_clusters, trials = centres.shape[0], uniforms.shape[1]
    closest = np.empty(n)
    cumulative = np.empty(n)
    candidate = np.empty(n)
    best_distances = np.empty(n)
    centres[0, 0], centres[0, 1] = x0[first], x1[first]
    for i in range(n):
        closest[i] = (x0[i] - x0[first]) ** 2 + (x1[i] - x1[first]) ** 2
    for k in range(1, n_clusters):
        total = 0.0
        for i in range(n):
            total += closest[i]
            cumulative[i] = total
        if total <= 0.0:
            pick = min(int(uniforms[k - 1, 0] * n), n - 1)
            centres[k, 0], centres[k, 1] = x0[pick], x1[pick]
            continue
        best_sum = np.inf
        best_pick = 0
        for t in range(trials):
            pick = min(np.searchsorted(cumulative, uniforms[k - 1, t] * total), n - 1)
            px, py = x0[pick], x1[pick]
            candidate_sum = 0.0
            for i in range(n):
                d = (x0[i] - px) ** 2 + (x1[i] - py) ** 2
                d = min(d, closest[i])
                candidate[i] = d
                candidate_sum += d
            if candidate_sum < best_sum:
                best_sum, best_pick = candidate_sum, pick
                best_distances[:] = candidate
        centres[k, 0], centres[k, 1] = x0[best_pick], x1[best_pick]
        closest[:] = best_distances


@numba.njit(cache=True)
def lloyd(x0: np.ndarray, x1: np.ndarray, centres: np.ndarray, labels: np.ndarray,
          threshold: float, max_iter: int) -> int:
    """Lloyd's assignment/update steps from ``centres`` (K, 2), in place; eq. (12).

    Stops when the partition no longer changes, the centres move by less than
    ``threshold`` (sum of squared shifts) or after ``max_iter`` steps. An empty cluster is
    re-seeded with the point farthest from its centre, taken from a cluster that keeps at
    least one member. Writes ``labels`` (N,) int64 and returns the number of steps.
    """
    n = x0.size
    n_clusters = centres.shape[0]
    counts = np.zeros(n_clusters, dtype=np.int64)
    spread = np.empty(n)
    nearest = np.zeros(n, dtype=np.int64)
    sums = np.zeros((n_clusters, 2))
    labels[:] = -1
    steps = 0
    for _ in range(max_iter):
        steps += 1
        # assignment, component-major so that the inner loop over samples runs in SIMD lanes;
        # ties go to the lowest index, as argmin's
        spread[:] = np.inf
        for k in range(n_clusters):
            c0, c1 = centres[k, 0], centres[k, 1]
            for i in range(n):
                d = (x0[i] - c0) ** 2 + (x1[i] - c1) ** 2
                closer = d < spread[i]
                spread[i] = d if closer else spread[i]
                nearest[i] = k if closer else nearest[i]
        changed = False
        counts[:] = 0
        for i in range(n):
            if labels[i] != nearest[i]:
                changed = True
                labels[i] = nearest[i]
            counts[nearest[i]] += 1
        if not changed:
            break
        for k in range(n_clusters):
            if counts[k] > 0:
                continue
            far = -1
            far_d = -np.inf
            for i in range(n):
                if counts[labels[i]] > 1 and spread[i] > far_d:
                    far_d, far = spread[i], i
            if far < 0:
                break
            counts[labels[far]] -= 1
            labels[far] = k
            counts[k] = 1
            spread[far] = -np.inf
        sums[:] = 0.0
        for i in range(n):
            sums[labels[i], 0] += x0[i]
            sums[labels[i], 1] += x1[i]
        shift = 0.0
        for k in range(n_clusters):
            c = max(counts[k], 1)
            new0, new1 = sums[k, 0] / c, sums[k, 1] / c
            shift += (new0 - centres[k, 0]) ** 2 + (new1 - centres[k, 1]) ** 2
            centres[k, 0], centres[k, 1] = new0, new1
        if shift <= threshold:
            break
    return steps


@numba.njit(cache=True)
def log_density_coefficients(params: np.ndarray, coef: np.ndarray, coef32: np.ndarray) -> float:
    """Coefficients of the shifted log densities of eq. (11): ``coef @ features``.

    ``params`` (6, K): rows weight, mean x0, mean x1, covariance entries a = S00, b = S01,
    c = S11. Fills ``coef`` (K, 6) float64 and its float32 copy ``coef32`` so that
    ``coef[k] @ [x0^2, x0 x1, x1^2, x0, x1, 1] = log(alpha_k N(x; mu_k, Sigma_k)) - shift``
    (the precision matrix inverted in closed form) and returns ``shift``, the largest
    component peak ``max_k log(alpha_k N(mu_k; mu_k, Sigma_k))``, so every shifted log
    density is <= 0 and its exponential cannot overflow.
    """
    n_components = params.shape[1]
    peaks = np.empty(n_components)
    shift = -np.inf
    for k in range(n_components):
        det = params[3, k] * params[5, k] - params[4, k] * params[4, k]
        peaks[k] = math.log(params[0, k]) - _LOG_2PI - 0.5 * math.log(det)
        shift = max(shift, peaks[k])
    for k in range(n_components):
        w, m0, m1, a, b, c = params[:, k]
        det = a * c - b * b
        p00, p01, p11 = c / det, -b / det, a / det
        l0 = p00 * m0 + p01 * m1
        l1 = p01 * m0 + p11 * m1
        coef[k, 0] = -0.5 * p00
        coef[k, 1] = -p01
        coef[k, 2] = -0.5 * p11
        coef[k, 3] = l0
        coef[k, 4] = l1
        coef[k, 5] = peaks[k] - shift - 0.5 * (m0 * l0 + m1 * l1)
        for j in range(6):
            coef32[k, j] = coef[k, j]
    return shift


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _weighted_sums(density: np.ndarray, inverse_norm: np.ndarray,
                   features: np.ndarray) -> tuple[float, float, float, float, float, float]:
    """Sums over samples of r * [x0^2, x0 x1, x1^2, x0, x1] and of r, r = density / norm.

    The one loop compiled with reassociation (``fastmath={"reassoc", "contract"}``, no
    assumptions about NaN or inf): it lets the six sums run in SIMD lanes; the compiled order
    is fixed, so the result is still the same from run to run on a machine.
    """
    s00 = s01 = s11 = s0 = s1 = s = 0.0
    for i in range(density.size):
        r = density[i] * inverse_norm[i]
        s00 += r * features[0, i]
        s01 += r * features[1, i]
        s11 += r * features[2, i]
        s0 += r * features[3, i]
        s1 += r * features[4, i]
        s += r
    return s00, s01, s11, s0, s1, s


@numba.njit(cache=True)
def log_densities(coef32: np.ndarray, features32: np.ndarray, out: np.ndarray) -> None:
    """``out`` (K, N) float32 = ``coef32`` (K, 6) @ ``features32`` (6, N): the shifted log
    densities, an elementwise loop over samples (SIMD) rather than a BLAS call for 6 columns."""
    for k in range(coef32.shape[0]):
        c00, c01, c11, c0, c1, c = coef32[k]
        for i in range(features32.shape[1]):
            out[k, i] = (c00 * features32[0, i] + c01 * features32[1, i] + c11 * features32[2, i]
                         + c0 * features32[3, i] + c1 * features32[4, i] + c)


@numba.njit(cache=True)
def em_pass(densities: np.ndarray, features: np.ndarray, coef: np.ndarray, shift: float,
            previous: float, tol: float, reg_covar: float, eps: float,
            params: np.ndarray) -> tuple[float, bool]:
    """One EM iteration after the E-step's exponentials: eqs. (15), then the M-step.

    ``densities`` (K, N) float32: ``exp(coef @ features)``, the weighted component densities
    divided by ``exp(shift)``; ``features`` (6, N) float64 rows [x0^2, x0 x1, x1^2, x0, x1,
    1]; ``coef`` (K, 6), ``shift``: as returned by :func:`log_density_coefficients` for the
    current ``params`` (6, K). Computes each sample's normaliser (float64 sum over the K
    components) and the mean log-likelihood per sample; a sample whose normaliser is below
    :data:`UNDERFLOW` (far from every component) is recomputed in float64 with its own
    maximum. If the mean log-likelihood changed from ``previous`` by less than ``tol``,
    returns ``(mean_ll, True)`` and leaves ``params`` alone; otherwise runs the M-step into
    ``params``: responsibility-weighted sums of the features in float64, weights
    ``nk / N`` (``nk`` plus ``eps``), means, covariances with ``reg_covar`` on the diagonal
    and the determinant kept above ``reg_covar**2``; returns ``(mean_ll, False)``.
    """
    n_components, n = densities.shape
    norm = np.zeros(n)
    for k in range(n_components):
        for i in range(n):
            norm[i] += densities[k, i]
    log_sum = n * shift
    for i in range(n):
        if norm[i] < UNDERFLOW:
            peak = -np.inf
            for k in range(n_components):
                value = 0.0
                for j in range(6):
                    value += coef[k, j] * features[j, i]
                peak = max(peak, value)
            total = 0.0
            for k in range(n_components):
                value = 0.0
                for j in range(6):
                    value += coef[k, j] * features[j, i]
                e = math.exp(value - peak)
                densities[k, i] = e
                total += e
            norm[i] = total
            log_sum += peak
    # the log of each block's product of normalisers (each in [1e-30, K], so a product of 8
    # stays within float64's range): one log per 8 samples instead of one per sample
    product = 1.0
    for i in range(n):
        product *= norm[i]
        norm[i] = 1.0 / norm[i]
        if i % 8 == 7:
            log_sum += math.log(product)
            product = 1.0
    log_sum += math.log(product)
    mean_ll = log_sum / n
    if abs(mean_ll - previous) < tol:
        return mean_ll, True
    floor = reg_covar * reg_covar
    nk_total = 0.0
    for k in range(n_components):
        s00, s01, s11, s0, s1, s = _weighted_sums(densities[k], norm, features)
        nk = s + eps
        nk_total += nk
        m0, m1 = s0 / nk, s1 / nk
        a = max(s00 / nk - m0 * m0, 0.0) + reg_covar
        b = s01 / nk - m0 * m1
        c = max(s11 / nk - m1 * m1, 0.0) + reg_covar
        if a * c - b * b < floor:   # keep every matrix positive definite
            b = math.copysign(math.sqrt(max(a * c - floor, 0.0)), b) if b != 0.0 else 0.0
        params[0, k], params[1, k], params[2, k] = nk, m0, m1
        params[3, k], params[4, k], params[5, k] = a, b, c
    for k in range(n_components):
        params[0, k] /= nk_total
    return mean_ll, False


@numba.njit(cache=True)
def partition_moments(x0: np.ndarray, x1: np.ndarray, labels: np.ndarray,
                      params: np.ndarray) -> None:
    """Weights, means and (biased) covariances of the parts of a partition: eqs. (13)-(14).

    ``labels`` (N,) in 0..K-1; fills ``params`` (6, K) with rows weight, mean x0, mean x1,
    covariance entries S00, S01, S11 (two passes: means, then centred products). An empty
    part gets weight 0, mean 0 and covariance 0.
    """
    n_components = params.shape[1]
    n = x0.size
    params[:] = 0.0
    for i in range(n):
        k = labels[i]
        params[0, k] += 1.0
        params[1, k] += x0[i]
        params[2, k] += x1[i]
    for k in range(n_components):
        count = max(params[0, k], 1.0)
        params[1, k] /= count
        params[2, k] /= count
    for i in range(n):
        k = labels[i]
        d0, d1 = x0[i] - params[1, k], x1[i] - params[2, k]
        params[3, k] += d0 * d0
        params[4, k] += d0 * d1
        params[5, k] += d1 * d1
    for k in range(n_components):
        count = max(params[0, k], 1.0)
        params[3, k] /= count
        params[4, k] /= count
        params[5, k] /= count
        params[0, k] /= n


@numba.njit(cache=True)
def log_likelihood(x0: np.ndarray, x1: np.ndarray, params: np.ndarray) -> float:
    """Total log-likelihood of eq. (15) in float64, each sample's log-sum-exp shifted by its
    own maximum; ``params`` (6, K) as in :func:`log_density_coefficients`."""
    n_components = params.shape[1]
    constants = np.empty(n_components)
    precisions = np.empty((n_components, 3))
    for k in range(n_components):
        a, b, c = params[3, k], params[4, k], params[5, k]
        det = a * c - b * b
        precisions[k, 0], precisions[k, 1], precisions[k, 2] = c / det, -b / det, a / det
        constants[k] = math.log(params[0, k]) - _LOG_2PI - 0.5 * math.log(det)
    values = np.empty(n_components)
    total = 0.0
    for i in range(x0.size):
        peak = -np.inf
        for k in range(n_components):
            d0, d1 = x0[i] - params[1, k], x1[i] - params[2, k]
            value = constants[k] - 0.5 * (precisions[k, 0] * d0 * d0 + 2.0 * precisions[k, 1] * d0 * d1
                                          + precisions[k, 2] * d1 * d1)
            values[k] = value
            peak = max(peak, value)
        summed = 0.0
        for k in range(n_components):
            summed += math.exp(values[k] - peak)
        total += peak + math.log(summed)
    return total
