"""Two-dimensional Gaussian mixture models fitted by EM: eqs. (8)-(16).

Pure array functions on data ``X`` of shape (N, 2) whose columns are the DMP
phase and the forcing value, ``[xi_3, f]``. The 2x2 covariances are inverted
and their determinants taken in closed form, vectorised over components, which
is what makes the BIC sweep fast.

Numerical choices (the paper is silent on them):

* **Standardisation.** :func:`fit_gmm` runs k-means and EM on data scaled to
  zero mean and unit variance per column and maps the parameters back; the
  Gaussian likelihood is affine-equivariant, so the reported log-likelihood is
  that of the original data. Without it the forcing values (hundreds) swamp the
  phase (0..1) in the k-means distance of eq. (12), and clusters would slice
  the data by ``f`` instead of following the phase.
* **Covariance floor.** ``reg_covar`` (in standardised units, default 1e-6) is
  added to the diagonal of every covariance after each M-step, so no matrix is
  ever singular; components that lose all responsibility keep a tiny weight
  (``10 * eps``) instead of dividing by zero.
* **Convergence.** EM stops when the mean log-likelihood per sample changes by
  less than ``tol`` (default 1e-4, ten times tighter than scikit-learn's 1e-3) or after ``max_iter`` iterations.
  k-means (the initialisation) stops on scikit-learn's ``KMeans`` criterion, centres
  moving by less than 1e-4 of the data variance, rather than at Lloyd's fixed point:
  EM refines the partition anyway (see :func:`kmeans`).
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

import numpy as np
from threadpoolctl import ThreadpoolController

from .errors import ConvergenceWarning, InvalidInputError
from .validation import check_int

_LOG_2PI = float(np.log(2.0 * np.pi))
_EPS = 10.0 * np.finfo(float).eps
_UNDERFLOW = 1e-30   # a float32 normaliser below this is recomputed in float64 (em)


@functools.lru_cache(maxsize=1)
def _thread_pools() -> ThreadpoolController:
    """The process's BLAS/OpenMP pools (threadpoolctl), looked up once (~0.2 ms)."""
    return ThreadpoolController()


def one_blas_thread():
    """Context manager: BLAS on one thread inside (threadpoolctl), restored on exit.

    EM's matrix products are small (K <= 30 rows by 6 columns against N samples): a second BLAS
    thread saves little, and when another process holds a core it stalls them. Measured at
    K = 20-30, N = 4995 on the 2-core machine under load: 0.5-0.8 ms per EM iteration on one
    thread against 2-18 ms with OpenBLAS's default 2 threads.
    """
    return _thread_pools().limit(limits=1, user_api="blas")


@dataclass(frozen=True)
class GaussianMixture2D:
    """Parameters and fit statistics of one 2-D mixture (eqs. 8-10).

    Attributes
    ----------
    weights : ndarray (K,)        mixing weights alpha_k, summing to 1 (eq. 9)
    means : ndarray (K, 2)        means mu_k
    covariances : ndarray (K, 2, 2) covariances Sigma_k (symmetric positive definite)
    log_likelihood : float        total log-likelihood of the training data (eq. 15)
    n_iter : int                  EM iterations run
    converged : bool              whether EM met its tolerance
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    log_likelihood: float
    n_iter: int
    converged: bool

    @property
    def n_components(self) -> int:
        return int(self.weights.size)


def _check_data(X: np.ndarray) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != 2:
        raise InvalidInputError(f"GMM data must have shape (N, 2), got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise InvalidInputError("GMM data contain NaN or inf")
    return X


def _quadratic_features(X: np.ndarray) -> np.ndarray:
    """Per-sample features [x0^2, x0 x1, x1^2, x0, x1, 1] of 2-D data: shape (N, 6)."""
    x0, x1 = X[:, 0], X[:, 1]
    return np.column_stack([x0 * x0, x0 * x1, x1 * x1, x0, x1, np.ones_like(x0)])


def kmeans(X: np.ndarray, n_clusters: int, rng: np.random.Generator,
           max_iter: int = 300, tol: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """k-means partition of 2-D data ``X`` (N, 2) minimising eq. (12).

    k-means++ seeding from ``rng`` (greedy, 2 + log K trials per centre, as
    scikit-learn does), then Lloyd's assignment/update steps until the partition no
    longer changes, the centres move by less than ``tol`` (sum of squared shifts,
    relative to the mean variance of the columns: scikit-learn's ``KMeans`` criterion
    and default, the initialisation scikit-learn's ``GaussianMixture`` uses; ``tol=0``
    runs Lloyd to its fixed point) or ``max_iter``. EM refines the partition
    afterwards, so the last few Lloyd steps, which move a handful of points, buy
    nothing but time (80-300 steps to the fixed point against 6-33 at tol 1e-4 on the
    forcing data of ``benchmarks/bench_motion.py``). An empty cluster is re-seeded with
    the point farthest from its centre. Returns ``(labels (N,), centres (K, 2))``; the
    centres are the means of the returned labels' members.
    """
    X = _check_data(X)
    n = X.shape[0]
    x0 = np.ascontiguousarray(X[:, 0], dtype=float)
    x1 = np.ascontiguousarray(X[:, 1], dtype=float)
    centres = np.empty((n_clusters, 2))
    centres[0] = X[rng.integers(n)]
    closest = (x0 - centres[0, 0]) ** 2 + (x1 - centres[0, 1]) ** 2
    trials = 2 + int(np.log(n_clusters))          # greedy k-means++, as scikit-learn does
    for k in range(1, n_clusters):
        total = closest.sum()
        if total <= 0.0:
            centres[k] = X[rng.integers(n)]
            continue
        picks = np.minimum(np.searchsorted(np.cumsum(closest), rng.random(trials) * total), n - 1)
        candidate_distances = (x0[None, :] - x0[picks][:, None]) ** 2
        candidate_distances += (x1[None, :] - x1[picks][:, None]) ** 2
        np.minimum(closest[None, :], candidate_distances, out=candidate_distances)
        best = int(np.argmin(candidate_distances.sum(axis=1)))
        centres[k] = X[picks[best]]
        closest = candidate_distances[best]
    threshold = tol * float(np.mean(X.var(axis=0)))
    labels = np.full(n, -1)
    for _ in range(max_iter):
        distances = (x0[None, :] - centres[:, 0:1]) ** 2        # (K, N)
        distances += (x1[None, :] - centres[:, 1:2]) ** 2
        new_labels = np.argmin(distances, axis=0)
        if np.array_equal(new_labels, labels):
            break
        labels = new_labels
        counts = np.bincount(labels, minlength=n_clusters)
        if np.any(counts == 0):
            # re-seed each empty cluster with a distinct point far from its centre, taken
            # from a cluster that keeps at least one member
            spread = distances[labels, np.arange(n)]
            for k in np.flatnonzero(counts == 0):
                spread[counts[labels] <= 1] = -np.inf
                far = int(np.argmax(spread))
                if not np.isfinite(spread[far]):
                    break
                counts[labels[far]] -= 1
                labels[far] = k
                counts[k] = 1
                spread[far] = -np.inf
        counts = np.maximum(counts, 1)
        previous = centres.copy()
        centres[:, 0] = np.bincount(labels, weights=x0, minlength=n_clusters) / counts
        centres[:, 1] = np.bincount(labels, weights=x1, minlength=n_clusters) / counts
        if np.sum((centres - previous) ** 2) <= threshold:
            break
    return labels, centres


def init_from_partition(X: np.ndarray, labels: np.ndarray, n_components: int,
                        reg_covar: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Initial weights, means and covariances from a partition: eqs. (13)-(14)."""
    counts = np.bincount(labels, minlength=n_components).astype(float)
    weights = counts / counts.sum()
    means = np.stack([np.bincount(labels, weights=X[:, d], minlength=n_components)
                      for d in range(2)], axis=1) / np.maximum(counts, 1.0)[:, None]
    covariances = np.empty((n_components, 2, 2))
    for k in range(n_components):
        members = X[labels == k] - means[k]
        covariances[k] = members.T @ members / max(members.shape[0], 1)
    covariances[:, 0, 0] += reg_covar
    covariances[:, 1, 1] += reg_covar
    return weights, means, covariances


def _log_density_coefficients(weights: np.ndarray, m0: np.ndarray, m1: np.ndarray,
                              a: np.ndarray, b: np.ndarray, c: np.ndarray,
                              out: np.ndarray) -> float:
    """Fill ``out`` (K, 6) so that ``out @ features = log(alpha_k N(x; mu_k, Sigma_k)) - shift``.

    Expands the quadratic form of eq. (11) with the precision matrix
    P = Sigma^-1 (2x2, closed form), so one matrix product with the quadratic
    features [x0^2, x0 x1, x1^2, x0, x1, 1] evaluates every component at every sample.
    Inputs are per component (K,): weights alpha, means (m0, m1), covariance
    entries [[a, b], [b, c]]. ``shift`` (returned) is the largest peak value
    ``max_k log(alpha_k N(mu_k; mu_k, Sigma_k))``, so every shifted log density is
    <= 0 and its exponential cannot overflow.
    """
    det = a * c - b * b
    p00, p01, p11 = c / det, -b / det, a / det
    l0 = p00 * m0 + p01 * m1
    l1 = p01 * m0 + p11 * m1
    peak = np.log(weights) - _LOG_2PI - 0.5 * np.log(det)
    shift = float(peak.max())
    out[:, 0] = -0.5 * p00
    out[:, 1] = -p01
    out[:, 2] = -0.5 * p11
    out[:, 3] = l0
    out[:, 4] = l1
    out[:, 5] = peak - shift - 0.5 * (m0 * l0 + m1 * l1)
    return shift


def component_log_density(X: np.ndarray, means: np.ndarray,
                          covariances: np.ndarray) -> np.ndarray:
    """log N(x_n; mu_k, Sigma_k) of eq. (11) for every component: shape (K, N)."""
    X = np.asarray(X, dtype=float)
    a = covariances[:, 0, 0][:, None]
    b = covariances[:, 0, 1][:, None]
    c = covariances[:, 1, 1][:, None]
    det = a * c - b * b
    dx = X[:, 0][None, :] - means[:, 0][:, None]
    dy = X[:, 1][None, :] - means[:, 1][:, None]
    mahalanobis = (c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det
    return -0.5 * mahalanobis - _LOG_2PI - 0.5 * np.log(det)


def log_likelihood(X: np.ndarray, weights: np.ndarray, means: np.ndarray,
                   covariances: np.ndarray) -> float:
    """Total log-likelihood log p(X | pi) of the mixture, eq. (15)."""
    X = _check_data(X)
    log_weighted = component_log_density(X, means, covariances) + np.log(weights)[:, None]
    peak = log_weighted.max(axis=0)
    return float(np.sum(peak + np.log(np.exp(log_weighted - peak).sum(axis=0))))


def em(X: np.ndarray, weights: np.ndarray, means: np.ndarray, covariances: np.ndarray, *,
       reg_covar: float = 1e-6, tol: float = 1e-4, max_iter: int = 500) -> GaussianMixture2D:
    """Expectation-maximisation from the given start, maximising eq. (15).

    ``X`` (N, 2), best standardised (the quadratic forms are expanded, which is
    accurate for data of unit scale); ``weights`` (K,), ``means`` (K, 2),
    ``covariances`` (K, 2, 2). Stops when the mean log-likelihood per sample
    changes by less than ``tol``. Both steps are matrix products with the
    quadratic features of the data: E-step ``coef @ features`` (K, N), M-step
    ``responsibilities @ (features / norm).T`` (the weighted sufficient statistics;
    dividing the (6, N) features by each sample's normaliser instead of the (K, N)
    responsibilities saves a pass over the largest array).

    The E-step runs in float32 (log densities, exponentials, each sample's normaliser
    over the K components and its log): relative error ~1e-6 in the responsibilities,
    far below the EM tolerance, at half the memory traffic of float64; the
    log-likelihood's sum over samples and the M-step are accumulated in float64, and
    the log-likelihood returned is recomputed in float64. The log densities are
    shifted by one scalar, the largest component peak
    (see :func:`_log_density_coefficients`), instead of by each sample's maximum,
    which saves two more passes; samples whose shifted densities all underflow
    (normaliser below 1e-30, far from every component) are recomputed exactly in
    float64 with their own maximum, so the result does not depend on the shortcut.
    """
    n = X.shape[0]
    n_components = weights.size
    features = np.ascontiguousarray(_quadratic_features(X).T)      # (6, N) float64
    features32 = features.astype(np.float32)
    w = weights.astype(float)
    m0, m1 = means[:, 0].astype(float), means[:, 1].astype(float)
    a = covariances[:, 0, 0].astype(float)
    b = covariances[:, 0, 1].astype(float)
    c = covariances[:, 1, 1].astype(float)
    coef = np.empty((n_components, 6))
    coef32 = np.empty((n_components, 6), dtype=np.float32)
    densities = np.empty((n_components, n), dtype=np.float32)
    densities64 = np.empty((n_components, n))
    floor = reg_covar * reg_covar
    previous = -np.inf
    converged = False
    n_iter = 0
    while n_iter < max_iter:
        n_iter += 1
        shift = _log_density_coefficients(w, m0, m1, a, b, c, coef)
        coef32[...] = coef
        np.matmul(coef32, features32, out=densities)                 # shifted log densities
        np.exp(densities, out=densities)
        norm = densities.sum(axis=0)                                 # (N,) float32
        log_norm_sum = n * shift
        if norm.min() < _UNDERFLOW:
            far = np.flatnonzero(norm < _UNDERFLOW)
            exact = coef @ features[:, far]
            peak = exact.max(axis=0)
            exact = np.exp(exact - peak)
            densities[:, far] = exact
            norm[far] = exact.sum(axis=0)
            log_norm_sum += float(peak.sum())
        mean_ll = (float(np.log(norm).sum(dtype=float)) + log_norm_sum) / n
        if abs(mean_ll - previous) < tol:
            converged = True
            break
        previous = mean_ll
        # weighted sufficient statistics, (K, 6): sums of r * [x0^2, x0 x1, x1^2, x0, x1, 1]
        densities64[...] = densities
        stats = densities64 @ (features / norm).T
        nk = stats[:, 5] + _EPS
        w = nk / nk.sum()
        m0 = stats[:, 3] / nk
        m1 = stats[:, 4] / nk
        a = np.maximum(stats[:, 0] / nk - m0 * m0, 0.0) + reg_covar
        b = stats[:, 1] / nk - m0 * m1
        c = np.maximum(stats[:, 2] / nk - m1 * m1, 0.0) + reg_covar
        shrink = a * c - b * b < floor
        if shrink.any():   # keep every matrix positive definite
            b[shrink] = np.sign(b[shrink]) * np.sqrt(np.maximum(a[shrink] * c[shrink] - floor, 0.0))
    if not converged:
        warnings.warn(f"EM did not converge in max_iter={max_iter} iterations ({n_components} components, "
                      f"{n} samples): raise max_iter or tol", ConvergenceWarning, stacklevel=2)
    means = np.column_stack([m0, m1])
    covariances = np.empty((n_components, 2, 2))
    covariances[:, 0, 0] = a
    covariances[:, 0, 1] = covariances[:, 1, 0] = b
    covariances[:, 1, 1] = c
    # report the float64 log-likelihood of the returned parameters
    total = log_likelihood(X, w, means, covariances)
    return GaussianMixture2D(w, means, covariances, total, n_iter, converged)


def bic_score(log_likelihood_value: float, n_components: int, n_samples: int) -> float:
    """Bayesian information criterion of eq. (16): -2 log p + (6K - 1) log N."""
    return -2.0 * log_likelihood_value + (6 * n_components - 1) * np.log(n_samples)


def fit_gmm(X: np.ndarray, n_components: int, *, rng: np.random.Generator | int | None = 0,
            n_init: int = 1, reg_covar: float = 1e-6, tol: float = 1e-4,
            max_iter: int = 500) -> GaussianMixture2D:
    """Fit a K-component mixture to ``X`` (N, 2): k-means init (12-14), then EM (15).

    Runs on standardised data (see the module docstring) and returns the
    parameters and log-likelihood in the original units, with BLAS on one thread
    (:func:`one_blas_thread`). With ``n_init > 1`` the
    best of several k-means++ seeds (highest log-likelihood) is kept.
    """
    X = _check_data(X)
    n_components = check_int("n_components", n_components, minimum=1)
    if X.shape[0] < n_components:
        raise InvalidInputError(
            f"cannot fit {n_components} components to {X.shape[0]} samples"
        )
    n_init = check_int("n_init", n_init, minimum=1)
    rng = np.random.default_rng(rng)
    centre = X.mean(axis=0)
    scale = X.std(axis=0)
    scale[scale <= 0.0] = 1.0
    Z = (X - centre) / scale
    best: GaussianMixture2D | None = None
    with one_blas_thread():
        for _ in range(n_init):
            labels, _ = kmeans(Z, n_components, rng)
            start = init_from_partition(Z, labels, n_components, reg_covar)
            result = em(Z, *start, reg_covar=reg_covar, tol=tol, max_iter=max_iter)
            if best is None or result.log_likelihood > best.log_likelihood:
                best = result
    means = best.means * scale + centre
    covariances = best.covariances * np.outer(scale, scale)[None, :, :]
    total = best.log_likelihood - X.shape[0] * float(np.sum(np.log(scale)))
    return GaussianMixture2D(best.weights, means, covariances, total, best.n_iter, best.converged)


def fit_gmm_bic(X: np.ndarray, max_components: int, *,
                rng: np.random.Generator | int | None = 0, patience: int | None = None,
                **kwargs) -> tuple[GaussianMixture2D, np.ndarray]:
    """Fit K = 1, 2, ... and keep the lowest BIC, eq. (16).

    Returns ``(best_mixture, bic)`` where ``bic`` has shape (max_components,)
    with the score of each K tried (index K - 1; ``inf`` for K not tried). With
    ``patience`` the sweep stops once BIC has not improved for that many consecutive K
    (the choice is then interior: the next ``patience`` K were all worse); None tries every
    K up to ``max_components``. Each K gets its own child seed, so a sweep is reproducible
    and a K's fit does not depend on where the sweep stops. Other keyword arguments go to
    :func:`fit_gmm`; EM non-convergence of the sweep's fits is warned about once, for the
    chosen K only (:class:`~dmp_pipeline.errors.ConvergenceWarning`).
    """
    X = _check_data(X)
    max_components = check_int("max_components", max_components, minimum=1)
    if patience is not None:
        patience = check_int("patience", patience, minimum=1)
    rng = np.random.default_rng(rng)
    seeds = rng.integers(0, 2**63 - 1, size=max_components)
    scores = np.full(max_components, np.inf)
    best: GaussianMixture2D | None = None
    since_best = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        for k in range(1, min(max_components, X.shape[0]) + 1):
            mixture = fit_gmm(X, k, rng=int(seeds[k - 1]), **kwargs)
            scores[k - 1] = bic_score(mixture.log_likelihood, k, X.shape[0])
            if best is None or scores[k - 1] < scores[best.n_components - 1]:
                best, since_best = mixture, 0
            else:
                since_best += 1
                if patience is not None and since_best >= patience:
                    break
    if not best.converged:
        warnings.warn(f"EM did not converge for the chosen K = {best.n_components} ({X.shape[0]} samples): "
                      f"raise max_iter or tol", ConvergenceWarning, stacklevel=2)
    return best, scores
