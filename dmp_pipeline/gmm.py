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
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .errors import ConvergenceWarning, InvalidInputError
from .validation import check_int

_LOG_2PI = float(np.log(2.0 * np.pi))
_EPS = 10.0 * np.finfo(float).eps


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
           max_iter: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """k-means partition of ``X`` (N, D) minimising eq. (12).

    k-means++ seeding from ``rng``, then Lloyd's assignment/update steps until
    the partition no longer changes (or ``max_iter``). An empty cluster is
    re-seeded with the point farthest from its centre. Returns ``(labels (N,),
    centres (K, D))``.
    """
    n = X.shape[0]
    centres = np.empty((n_clusters, X.shape[1]))
    centres[0] = X[rng.integers(n)]
    closest = np.sum((X - centres[0]) ** 2, axis=1)
    trials = 2 + int(np.log(n_clusters))          # greedy k-means++, as scikit-learn does
    for k in range(1, n_clusters):
        total = closest.sum()
        if total <= 0.0:
            centres[k] = X[rng.integers(n)]
            continue
        picks = np.minimum(np.searchsorted(np.cumsum(closest), rng.random(trials) * total), n - 1)
        candidate_distances = np.minimum(
            closest[None, :], np.sum((X[None, :, :] - X[picks][:, None, :]) ** 2, axis=2))
        best = int(np.argmin(candidate_distances.sum(axis=1)))
        centres[k] = X[picks[best]]
        closest = candidate_distances[best]
    squared_norms = np.sum(X * X, axis=1)
    labels = np.full(n, -1)
    for _ in range(max_iter):
        distances = squared_norms[:, None] - 2.0 * X @ centres.T + np.sum(centres**2, axis=1)
        new_labels = np.argmin(distances, axis=1)
        if np.array_equal(new_labels, labels):
            break
        labels = new_labels
        counts = np.bincount(labels, minlength=n_clusters)
        if np.any(counts == 0):
            # re-seed each empty cluster with a distinct point far from its centre, taken
            # from a cluster that keeps at least one member
            spread = distances[np.arange(n), labels].copy()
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
        for d in range(X.shape[1]):
            centres[:, d] = np.bincount(labels, weights=X[:, d], minlength=n_clusters) / counts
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


def _log_density_coefficients(weights: np.ndarray, means: np.ndarray,
                              covariances: np.ndarray) -> np.ndarray:
    """Coefficients (6, K) such that features @ coef = log(alpha_k N(x; mu_k, Sigma_k)).

    Expands the quadratic form of eq. (11) with the precision matrix
    P = Sigma^-1 (2x2, closed form), so one matrix product evaluates every
    component at every sample.
    """
    a, b, c = covariances[:, 0, 0], covariances[:, 0, 1], covariances[:, 1, 1]
    det = a * c - b * b
    p00, p01, p11 = c / det, -b / det, a / det
    m0, m1 = means[:, 0], means[:, 1]
    l0 = p00 * m0 + p01 * m1
    l1 = p01 * m0 + p11 * m1
    constant = (np.log(weights) - _LOG_2PI - 0.5 * np.log(det)
                - 0.5 * (m0 * l0 + m1 * l1))
    return np.stack([-0.5 * p00, -p01, -0.5 * p11, l0, l1, constant])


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
    quadratic features of the data: E-step ``features @ coef`` (N, K), M-step
    ``responsibilities.T @ features`` (the weighted sufficient statistics).
    """
    n = X.shape[0]
    # The E-step runs in float32 (log densities, exponentials, normalisation): relative
    # error ~1e-6 in the responsibilities, far below the EM tolerance, at half the memory
    # traffic of float64; the log-likelihood and the M-step are accumulated in float64.
    features = np.ascontiguousarray(_quadratic_features(X).T)      # (6, N) float64
    features32 = features.astype(np.float32)
    weights, means, covariances = weights.copy(), means.copy(), covariances.copy()
    previous = -np.inf
    converged = False
    total = -np.inf
    n_iter = 0
    while n_iter < max_iter:
        n_iter += 1
        coef = _log_density_coefficients(weights, means, covariances).T
        log_weighted = coef.astype(np.float32) @ features32          # (K, N) float32
        peak = log_weighted.max(axis=0)                              # (N,)
        log_weighted -= peak
        responsibilities = np.exp(log_weighted, out=log_weighted)
        norm = responsibilities.sum(axis=0)
        total = float(np.sum(np.log(norm), dtype=float) + np.sum(peak, dtype=float))
        mean_ll = total / n
        if abs(mean_ll - previous) < tol:
            converged = True
            break
        previous = mean_ll
        responsibilities /= norm
        # weighted sufficient statistics, (K, 6): sums of r * [x0^2, x0 x1, x1^2, x0, x1, 1]
        stats = responsibilities.astype(float) @ features.T
        nk = stats[:, 5] + _EPS
        weights = nk / nk.sum()
        m0 = stats[:, 3] / nk
        m1 = stats[:, 4] / nk
        means = np.column_stack([m0, m1])
        covariances = np.empty((weights.size, 2, 2))
        covariances[:, 0, 0] = np.maximum(stats[:, 0] / nk - m0 * m0, 0.0) + reg_covar
        covariances[:, 0, 1] = covariances[:, 1, 0] = stats[:, 1] / nk - m0 * m1
        covariances[:, 1, 1] = np.maximum(stats[:, 2] / nk - m1 * m1, 0.0) + reg_covar
        det = covariances[:, 0, 0] * covariances[:, 1, 1] - covariances[:, 0, 1] ** 2
        floor = reg_covar * reg_covar
        if np.any(det < floor):   # keep every matrix positive definite
            shrink = det < floor
            limit = np.sqrt(np.maximum(covariances[shrink, 0, 0] * covariances[shrink, 1, 1]
                                       - floor, 0.0))
            covariances[shrink, 0, 1] = covariances[shrink, 1, 0] = (
                np.sign(covariances[shrink, 0, 1]) * limit)
    if not converged:
        warnings.warn(f"EM did not converge in max_iter={max_iter} iterations ({weights.size} components, "
                      f"{n} samples): raise max_iter or tol", ConvergenceWarning, stacklevel=2)
    # report the float64 log-likelihood of the returned parameters
    total = log_likelihood(X, weights, means, covariances)
    return GaussianMixture2D(weights, means, covariances, total, n_iter, converged)


def bic_score(log_likelihood_value: float, n_components: int, n_samples: int) -> float:
    """Bayesian information criterion of eq. (16): -2 log p + (6K - 1) log N."""
    return -2.0 * log_likelihood_value + (6 * n_components - 1) * np.log(n_samples)


def fit_gmm(X: np.ndarray, n_components: int, *, rng: np.random.Generator | int | None = 0,
            n_init: int = 1, reg_covar: float = 1e-6, tol: float = 1e-4,
            max_iter: int = 500) -> GaussianMixture2D:
    """Fit a K-component mixture to ``X`` (N, 2): k-means init (12-14), then EM (15).

    Runs on standardised data (see the module docstring) and returns the
    parameters and log-likelihood in the original units. With ``n_init > 1`` the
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
