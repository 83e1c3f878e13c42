"""2-D Gaussian mixtures by k-means + EM with BIC selection: eqs. (8)-(16)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.stats import multivariate_normal
from sklearn.cluster import KMeans
from sklearn.mixture import GaussianMixture

from dmp_pipeline import gmm

TRUE_MEANS = np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 6.0]])
TRUE_COVS = np.array([[[1.0, 0.3], [0.3, 0.5]],
                      [[0.5, -0.2], [-0.2, 1.0]],
                      [[0.8, 0.0], [0.0, 0.8]]])
TRUE_WEIGHTS = np.array([0.3, 0.3, 0.4])


def three_blobs(seed: int, n: int = 600) -> np.ndarray:
    """Samples of a well-separated 3-component 2-D mixture, shape (n, 2)."""
    rng = np.random.default_rng(seed)
    labels = rng.choice(3, n, p=TRUE_WEIGHTS)
    chol = np.linalg.cholesky(TRUE_COVS)
    return TRUE_MEANS[labels] + np.einsum("nij,nj->ni", chol[labels], rng.standard_normal((n, 2)))


def assert_valid_mixture(mixture: gmm.GaussianMixture2D, n_components: int) -> None:
    """Finite parameters, weights on the simplex, symmetric positive definite covariances."""
    assert mixture.weights.shape == (n_components,)
    assert mixture.means.shape == (n_components, 2)
    assert mixture.covariances.shape == (n_components, 2, 2)
    for array in (mixture.weights, mixture.means, mixture.covariances):
        assert np.all(np.isfinite(array))
    assert np.all(mixture.weights >= 0.0)
    assert mixture.weights.sum() == pytest.approx(1.0, abs=1e-9)
    cov = mixture.covariances
    np.testing.assert_array_equal(cov, np.transpose(cov, (0, 2, 1)))
    det = cov[:, 0, 0] * cov[:, 1, 1] - cov[:, 0, 1] ** 2
    assert np.all(cov[:, 0, 0] > 0) and np.all(det > 0)
    np.linalg.cholesky(cov)                  # raises LinAlgError for a non-PD matrix
    assert np.isfinite(mixture.log_likelihood)


# --------------------------------------------------------------------------- model selection (eq. 16)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bic_picks_the_true_number_of_components(seed):
    X = three_blobs(seed)
    best, scores = gmm.fit_gmm_bic(X, 6, rng=seed, n_init=3)
    assert best.n_components == 3
    assert scores.shape == (6,)
    assert np.all(np.isfinite(scores))
    assert int(np.argmin(scores)) == 2
    assert_valid_mixture(best, 3)
    # the recovered components are the true ones (matched by nearest mean)
    for mean in TRUE_MEANS:
        assert np.min(np.linalg.norm(best.means - mean, axis=1)) < 0.3


def test_bic_score_formula():
    assert gmm.bic_score(-100.0, 3, 500) == pytest.approx(200.0 + 17 * np.log(500))
    assert gmm.bic_score(10.0, 1, 20) == pytest.approx(-20.0 + 5 * np.log(20))


def test_bic_sweep_reproducible_and_inf_beyond_sample_count():
    X = three_blobs(4, n=5)
    best, scores = gmm.fit_gmm_bic(X, 8, rng=11)
    assert np.all(np.isfinite(scores[:5]))
    assert np.all(np.isinf(scores[5:]))            # K > N is never evaluated
    again, scores_again = gmm.fit_gmm_bic(X, 8, rng=11)
    np.testing.assert_array_equal(scores, scores_again)
    np.testing.assert_array_equal(best.means, again.means)


# --------------------------------------------------------------------------- EM vs scikit-learn (eq. 15)
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n_components", [1, 3, 4])
def test_log_likelihood_within_one_percent_of_sklearn(seed, n_components):
    X = three_blobs(seed)
    ours = gmm.fit_gmm(X, n_components, rng=0, n_init=5)
    reference = GaussianMixture(n_components=n_components, covariance_type="full",
                                init_params="kmeans", random_state=0).fit(X)
    sklearn_total = reference.score(X) * X.shape[0]
    # measured: |relative difference| <= 4e-3 (K = 4), ~1e-11 for K = 1 and 3
    assert abs(ours.log_likelihood - sklearn_total) <= 0.01 * abs(sklearn_total)
    assert ours.converged


def test_single_component_fit_is_the_sample_gaussian():
    X = three_blobs(3, n=400)
    mixture = gmm.fit_gmm(X, 1, rng=0)
    np.testing.assert_allclose(mixture.means[0], X.mean(axis=0), atol=1e-10)
    np.testing.assert_allclose(mixture.covariances[0], np.cov(X.T, bias=True), rtol=1e-5, atol=1e-5)


def test_reported_log_likelihood_matches_scipy_density():
    X = three_blobs(5, n=300)
    mixture = gmm.fit_gmm(X, 3, rng=0, n_init=3)
    density = sum(w * multivariate_normal(m, c).pdf(X)
                  for w, m, c in zip(mixture.weights, mixture.means, mixture.covariances,
                                     strict=True))
    expected = float(np.sum(np.log(density)))
    assert mixture.converged
    assert mixture.log_likelihood == pytest.approx(expected, rel=1e-6)
    assert gmm.log_likelihood(X, mixture.weights, mixture.means, mixture.covariances) == \
        pytest.approx(expected, rel=1e-10)


def test_component_log_density_matches_scipy():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(50, 2))
    means = np.array([[0.0, 1.0], [-2.0, 0.5]])
    covs = np.array([[[2.0, 0.4], [0.4, 0.3]], [[0.1, -0.05], [-0.05, 4.0]]])
    ours = gmm.component_log_density(X, means, covs)
    expected = np.stack([multivariate_normal(m, c).logpdf(X) for m, c in zip(means, covs,
                                                                              strict=True)])
    np.testing.assert_allclose(ours, expected, rtol=1e-10)


def test_em_log_likelihood_never_decreases():
    X = three_blobs(0, n=400)
    Z = (X - X.mean(axis=0)) / X.std(axis=0)
    start = (np.array([0.2, 0.3, 0.5]), np.array([[0.0, 0.0], [0.5, 0.5], [-0.5, 0.5]]),
             np.tile(np.eye(2), (3, 1, 1)))
    values = []
    for iterations in (1, 2, 3, 5, 8, 13, 21):
        result = gmm.em(Z, *start, max_iter=iterations)
        values.append(gmm.log_likelihood(Z, result.weights, result.means, result.covariances))
    assert np.all(np.diff(values) >= -1e-9)
    assert values[-1] > values[0] + 10.0


def test_em_reported_log_likelihood_belongs_to_returned_parameters():
    """When EM stops at max_iter, log_likelihood must be that of the returned mixture.

    Bug: em() evaluates the likelihood, then runs one more M-step and returns the
    updated parameters with the likelihood of the previous ones.
    """
    X = three_blobs(0, n=400)
    Z = (X - X.mean(axis=0)) / X.std(axis=0)
    start = (np.array([0.2, 0.3, 0.5]), np.array([[0.0, 0.0], [0.5, 0.5], [-0.5, 0.5]]),
             np.tile(np.eye(2), (3, 1, 1)))
    result = gmm.em(Z, *start, max_iter=2)
    assert not result.converged
    actual = gmm.log_likelihood(Z, result.weights, result.means, result.covariances)
    assert result.log_likelihood == pytest.approx(actual, rel=1e-6)


def test_fit_is_affine_equivariant():
    """Standardisation: rescaling a column rescales the parameters; log p shifts by N log|det A|."""
    X = three_blobs(1, n=300)
    scale = np.array([1e-3, 250.0])
    base = gmm.fit_gmm(X, 3, rng=4)
    scaled = gmm.fit_gmm(X * scale, 3, rng=4)
    np.testing.assert_allclose(scaled.weights, base.weights, rtol=1e-8)
    np.testing.assert_allclose(scaled.means, base.means * scale, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(scaled.covariances, base.covariances * np.outer(scale, scale),
                               rtol=1e-7, atol=1e-14)
    expected_shift = -X.shape[0] * np.sum(np.log(scale))
    assert scaled.log_likelihood - base.log_likelihood == pytest.approx(expected_shift, rel=1e-8)


# --------------------------------------------------------------------------- degenerate data
def degenerate_cases():
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 1.0, 200)
    return {
        "duplicates": (np.tile([[1.0, 2.0]], (50, 1)), 3),
        "collinear": (np.column_stack([x, 3.0 * x + 1.0]), 4),
        "constant_column": (np.column_stack([x, np.zeros_like(x)]), 3),
        "three_distinct_points_K5": (np.repeat([[0.0, 0.0], [1.0, 1.0], [2.0, 0.5]], 20, axis=0), 5),
        "two_points_K2": (np.array([[0.0, 0.0], [1.0, 1.0]]), 2),
        "badly_scaled": (np.column_stack([1e6 * x, 1e-6 * rng.standard_normal(200)]), 3),
    }


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("case", sorted(degenerate_cases()))
def test_degenerate_data_give_finite_positive_definite_covariances(case):
    X, n_components = degenerate_cases()[case]
    mixture = gmm.fit_gmm(X, n_components, rng=0)
    assert_valid_mixture(mixture, n_components)
    # positive definite also in the standardised units the floor is defined in
    scale = X.std(axis=0)
    scale[scale == 0] = 1.0
    standardised = mixture.covariances / np.outer(scale, scale)
    assert np.all(np.linalg.eigvalsh(standardised) > 1e-8)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("case", sorted(degenerate_cases()))
def test_degenerate_data_bic_sweep_stays_finite(case):
    X, _ = degenerate_cases()[case]
    best, scores = gmm.fit_gmm_bic(X, 5, rng=0)
    assert_valid_mixture(best, best.n_components)
    assert np.isfinite(scores[best.n_components - 1])
    assert not np.any(np.isnan(scores))


# --------------------------------------------------------------------------- k-means (eqs. 12-14)
def test_kmeans_is_deterministic_for_a_seed():
    X = three_blobs(0)
    labels_a, centres_a = gmm.kmeans(X, 3, np.random.default_rng(7))
    labels_b, centres_b = gmm.kmeans(X, 3, np.random.default_rng(7))
    np.testing.assert_array_equal(labels_a, labels_b)
    np.testing.assert_array_equal(centres_a, centres_b)
    first = gmm.fit_gmm(X, 3, rng=7)
    second = gmm.fit_gmm(X, 3, rng=7)
    np.testing.assert_array_equal(first.means, second.means)
    np.testing.assert_array_equal(first.covariances, second.covariances)


def test_kmeans_finds_separated_clusters_like_sklearn():
    X = three_blobs(2)
    labels, centres = gmm.kmeans(X, 3, np.random.default_rng(0))
    assert np.bincount(labels, minlength=3).min() > 0
    # centres are the means of their members (Lloyd fixed point)
    for k in range(3):
        np.testing.assert_allclose(centres[k], X[labels == k].mean(axis=0), atol=1e-12)
    inertia = np.sum((X - centres[labels]) ** 2)
    reference = KMeans(3, n_init=10, random_state=0).fit(X).inertia_
    assert inertia == pytest.approx(reference, rel=1e-6)


def test_init_from_partition_is_eqs_13_14():
    X = three_blobs(3, n=90)
    labels = np.arange(90) % 3
    weights, means, covs = gmm.init_from_partition(X, labels, 3, reg_covar=0.0)
    np.testing.assert_allclose(weights, [1 / 3] * 3)
    for k in range(3):
        np.testing.assert_allclose(means[k], X[labels == k].mean(axis=0))
        np.testing.assert_allclose(covs[k], np.cov(X[labels == k].T, bias=True), atol=1e-12)


def test_kmeans_with_more_clusters_than_distinct_points_has_no_nan():
    """Empty clusters must be re-seeded (docstring), so no centre is NaN.

    Bug: gmm.kmeans re-seeds every empty cluster with the same stale "farthest"
    point (distances are not updated after a move), so with several empty
    clusters some stay empty and their centre becomes 0/0 = NaN (RuntimeWarning
    'invalid value encountered in divide', gmm.py line 111).
    """
    X = np.repeat([[0.0, 0.0], [1.0, 1.0], [2.0, 0.5]], 20, axis=0)
    labels, centres = gmm.kmeans(X, 5, np.random.default_rng(0))
    assert np.all(np.isfinite(centres))
    assert np.bincount(labels, minlength=5).min() > 0


def test_bic_sweep_with_patience_stops_after_the_minimum_and_agrees_with_the_full_sweep():
    rng = np.random.default_rng(3)
    centres = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]])
    X = np.concatenate([c + rng.normal(size=(300, 2)) * 0.5 for c in centres])
    full, full_scores = gmm.fit_gmm_bic(X, 10, rng=1)
    early, early_scores = gmm.fit_gmm_bic(X, 10, rng=1, patience=2)
    assert full.n_components == early.n_components == 3
    tried = np.isfinite(early_scores)
    assert tried.sum() == 3 + 2                                   # K = 1..3, then two worse ones
    np.testing.assert_array_equal(early_scores[tried], full_scores[tried])   # same seeds per K


def test_a_bic_choice_at_the_cap_is_warned_about():
    from dmp_pipeline import GMMDMP
    from dmp_pipeline.errors import ModelSelectionWarning
    from dmp_pipeline.synthetic import synthetic_demos

    demos = synthetic_demos(3, 2, 200, seed=0)
    with pytest.warns(ModelSelectionWarning, match="max_components=2"):
        model = GMMDMP(max_components=2).fit(demos)
    assert model.bic_at_cap_.all()
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelSelectionWarning)
        assert not GMMDMP(max_components=40, bic_patience=3).fit(demos).bic_at_cap_.any()


def reference_em_step(X, weights, means, covariances, reg_covar):
    """One EM iteration in float64 with scipy's densities and a per-sample log-sum-exp."""
    from scipy.special import logsumexp
    log_weighted = np.stack([np.log(w) + multivariate_normal(m, c).logpdf(X)
                             for w, m, c in zip(weights, means, covariances, strict=True)])
    responsibilities = np.exp(log_weighted - logsumexp(log_weighted, axis=0))
    nk = responsibilities.sum(axis=1)
    new_means = responsibilities @ X / nk[:, None]
    new_covs = np.stack([(r[:, None] * (X - m)).T @ (X - m) / n
                         for r, m, n in zip(responsibilities, new_means, nk, strict=True)])
    new_covs[:, 0, 0] += reg_covar
    new_covs[:, 1, 1] += reg_covar
    return nk / nk.sum(), new_means, new_covs


def test_em_step_matches_float64_reference_also_for_samples_far_from_every_component():
    """The float32 E-step with one scalar shift must give the exact step of eqs. (15).

    The four outliers sit ~100 standard deviations from both components: their shifted
    float32 densities underflow to zero for every component, so em() must take its
    float64 path for them instead of dividing by a zero normaliser.
    """
    rng = np.random.default_rng(5)
    X = np.concatenate([rng.normal([0.0, 0.0], 0.1, size=(200, 2)),
                        rng.normal([1.0, 0.5], 0.1, size=(200, 2)),
                        [[10.0, 10.0], [-9.0, 8.0], [12.0, -10.0], [-11.0, -11.0]]])
    start = (np.array([0.5, 0.5]), np.array([[0.0, 0.0], [1.0, 0.5]]),
             np.tile(np.eye(2) * 0.01, (2, 1, 1)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", gmm.ConvergenceWarning)
        one_step = gmm.em(X, *start, reg_covar=1e-6, max_iter=1)
    weights, means, covs = reference_em_step(X, *start, reg_covar=1e-6)
    np.testing.assert_allclose(one_step.weights, weights, rtol=1e-5)
    np.testing.assert_allclose(one_step.means, means, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(one_step.covariances, covs, rtol=1e-4, atol=1e-6)
    assert np.isfinite(one_step.log_likelihood)


def test_kmeans_tolerance_zero_runs_lloyd_to_its_fixed_point():
    """tol=0: every point is assigned to its nearest centre and every centre is its members' mean;
    the default tol may stop earlier, but its centres are still the means of its labels."""
    X = np.concatenate([three_blobs(4), np.random.default_rng(4).uniform(-3, 9, size=(300, 2))])
    labels, centres = gmm.kmeans(X, 8, np.random.default_rng(1), tol=0.0)
    nearest = np.argmin(((X[:, None, :] - centres[None]) ** 2).sum(axis=2), axis=1)
    np.testing.assert_array_equal(labels, nearest)
    for labels, centres in (gmm.kmeans(X, 8, np.random.default_rng(1), tol=0.0),
                            gmm.kmeans(X, 8, np.random.default_rng(1))):
        for k in range(8):
            np.testing.assert_allclose(centres[k], X[labels == k].mean(axis=0), atol=1e-12)


def test_fits_run_blas_on_one_thread_and_restore_the_pools():
    """EM's small products stall with a second BLAS thread on a busy machine (gmm.one_blas_thread)."""
    from threadpoolctl import threadpool_info

    def blas_threads() -> list[int]:
        return [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]

    before = blas_threads()
    with gmm.one_blas_thread():
        assert blas_threads() and all(n == 1 for n in blas_threads())
    assert blas_threads() == before
    gmm.fit_gmm(three_blobs(0, n=200), 3, rng=0)
    assert blas_threads() == before
