"""Two-dimensional Gaussian mixture models fitted by EM: eqs. (8)-(16).

Pure array functions on data ``X`` of shape (N, 2) whose columns are the DMP
phase and the forcing value, ``[xi_3, f]``. The 2x2 covariances are inverted
and their determinants taken in closed form, and the inner loops of k-means and
EM are compiled (:mod:`._gmm_kernels`, numba), which is what makes the BIC sweep
fast.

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

from . import _gmm_kernels as _kernels
from .errors import ConvergenceWarning, InvalidInputError
from .validation import check_int

_LOG_2PI = float(np.log(2.0 * np.pi))
_EPS = 10.0 * np.finfo(float).eps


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
    trials = 2 + int(np.log(n_clusters))          # greedy k-means++, as scikit-learn does
    first = int(rng.integers(n))
    uniforms = rng.random((n_clusters - 1, trials))
    centres = np.empty((n_clusters, 2))
    _kernels.kmeans_plus_plus(x0, x1, first, uniforms, centres)
    labels = np.empty(n, dtype=np.int64)
    threshold = tol * 0.5 * (float(x0.var()) + float(x1.var()))
    _kernels.lloyd(x0, x1, centres, labels, threshold, int(max_iter))
    return labels, centres


def init_from_partition(X: np.ndarray, labels: np.ndarray, n_components: int,
                        reg_covar: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Initial weights, means and covariances from a partition: eqs. (13)-(14).

    ``reg_covar`` is added to the diagonal of every covariance."""
    params = np.empty((6, n_components))
    _kernels.partition_moments(np.ascontiguousarray(X[:, 0], dtype=float),
                               np.ascontiguousarray(X[:, 1], dtype=float),
                               np.ascontiguousarray(labels, dtype=np.int64), params)
    return params[0], params[1:3].T.copy(), _covariances(params[3], params[4], params[5], reg_covar)


def _covariances(a: np.ndarray, b: np.ndarray, c: np.ndarray, reg_covar: float = 0.0) -> np.ndarray:
    """(K, 2, 2) covariance matrices [[a + reg_covar, b], [b, c + reg_covar]] from (K,) entries."""
    covariances = np.empty((a.size, 2, 2))
    covariances[:, 0, 0] = a + reg_covar
    covariances[:, 0, 1] = covariances[:, 1, 0] = b
    covariances[:, 1, 1] = c + reg_covar
    return covariances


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
    """Total log-likelihood log p(X | pi) of the mixture, eq. (15), in float64."""
    X = _check_data(X)
    return _kernels.log_likelihood(np.ascontiguousarray(X[:, 0], dtype=float),
                                   np.ascontiguousarray(X[:, 1], dtype=float),
                                   _parameter_rows(weights, means, covariances))


def _parameter_rows(weights: np.ndarray, means: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """The kernels' (6, K) parameter layout: rows weight, mean x0, mean x1, S00, S01, S11."""
    params = np.empty((6, np.size(weights)))
    params[0] = weights
    params[1:3] = np.asarray(means).T
    params[3] = covariances[:, 0, 0]
    params[4] = covariances[:, 0, 1]
    params[5] = covariances[:, 1, 1]
    return params


def em(X: np.ndarray, weights: np.ndarray, means: np.ndarray, covariances: np.ndarray, *,
       reg_covar: float = 1e-6, tol: float = 1e-4, max_iter: int = 500) -> GaussianMixture2D:
    """Expectation-maximisation from the given start, maximising eq. (15).

    ``X`` (N, 2), best standardised (the quadratic forms are expanded, which is
    accurate for data of unit scale); ``weights`` (K,), ``means`` (K, 2),
    ``covariances`` (K, 2, 2). Stops when the mean log-likelihood per sample
    changes by less than ``tol``. Each iteration is three passes over the data
    (:mod:`._gmm_kernels`): the shifted log densities ``coef @ features`` (K, N) with
    the quadratic features [x0^2, x0 x1, x1^2, x0, x1, 1] of the data, their
    exponentials (numpy), then one compiled pass for each sample's normaliser, the
    log-likelihood and the M-step's responsibility-weighted sums of the features.

    The E-step runs in float32 (log densities and exponentials): relative error ~1e-6
    in the responsibilities, far below the EM tolerance, at half the memory traffic of
    float64; the normalisers, the log-likelihood and the M-step are accumulated in
    float64, and the log-likelihood returned is recomputed in float64 with each
    sample's own maximum. Inside the loop the log densities are shifted by one scalar,
    the largest component peak (see :func:`._gmm_kernels.log_density_coefficients`),
    instead of by each sample's maximum; samples whose shifted densities all underflow
    (normaliser below 1e-30, far from every component) are recomputed exactly in
    float64 with their own maximum, so the result does not depend on the shortcut.
    """
    n = X.shape[0]
    n_components = weights.size
    features = np.ascontiguousarray(_quadratic_features(X).T)      # (6, N) float64
    features32 = features.astype(np.float32)
    params = _parameter_rows(weights, means, covariances)
    coef = np.empty((n_components, 6))
    coef32 = np.empty((n_components, 6), dtype=np.float32)
    densities = np.empty((n_components, n), dtype=np.float32)
    previous = -np.inf
    converged = False
    n_iter = 0
    while n_iter < max_iter:
        n_iter += 1
        shift = _kernels.log_density_coefficients(params, coef, coef32)
        _kernels.log_densities(coef32, features32, densities)        # shifted log densities
        np.exp(densities, out=densities)
        previous, converged = _kernels.em_pass(densities, features, coef, shift, previous, tol,
                                               reg_covar, _EPS, params)
        if converged:
            break
    if not converged:
        warnings.warn(f"EM did not converge in max_iter={max_iter} iterations ({n_components} components, "
                      f"{n} samples): raise max_iter or tol", ConvergenceWarning, stacklevel=2)
    # report the float64 log-likelihood of the returned parameters
    total = _kernels.log_likelihood(features[3], features[4], params)
    w, means, covariances = params[0].copy(), params[1:3].T.copy(), _covariances(*params[3:])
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
