"""Gaussian mixture regression of the forcing term: eqs. (17)-(24)."""

from __future__ import annotations

import numpy as np
import pytest
from gmr import GMM
from scipy.stats import norm

from dmp_pipeline import GMMDMP
from dmp_pipeline.gmr import gmr


def random_mixture(n_components: int, seed: int):
    rng = np.random.default_rng(seed)
    weights = rng.dirichlet(np.ones(n_components))
    means = rng.normal(0.0, 2.0, (n_components, 2))
    factors = rng.normal(0.0, 1.0, (n_components, 2, 2))
    covariances = factors @ np.transpose(factors, (0, 2, 1)) + 0.1 * np.eye(2)
    return weights, means, covariances


def conditional_moments_gmr_package(mixture: GMM, xi: np.ndarray):
    """Mean and variance of gmr's conditional mixture p(f | xi), law of total variance."""
    means, variances = [], []
    for x in xi:
        conditional = mixture.condition([0], np.array([x]))
        mu = np.sum(conditional.priors * conditional.means[:, 0])
        second = np.sum(conditional.priors * (conditional.covariances[:, 0, 0]
                                              + conditional.means[:, 0] ** 2))
        means.append(mu)
        variances.append(second - mu**2)
    return np.array(means), np.array(variances)


@pytest.mark.parametrize("n_components,seed", [(1, 0), (2, 1), (4, 2), (7, 3)])
def test_mean_equals_gmr_package(n_components, seed):
    weights, means, covariances = random_mixture(n_components, seed)
    xi = np.linspace(-6.0, 6.0, 61)
    mean, variance = gmr(xi, weights, means, covariances)
    assert mean.shape == variance.shape == xi.shape
    reference = GMM(n_components=n_components, priors=weights, means=means,
                    covariances=covariances).predict(np.array([0]), xi[:, None])
    np.testing.assert_allclose(mean, reference[:, 0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("n_components,seed", [(1, 0), (3, 4), (6, 5)])
def test_variance_equals_gmr_package_conditional(n_components, seed):
    weights, means, covariances = random_mixture(n_components, seed)
    xi = np.linspace(-5.0, 5.0, 21)
    mean, variance = gmr(xi, weights, means, covariances)
    package = GMM(n_components=n_components, priors=weights, means=means, covariances=covariances)
    ref_mean, ref_variance = conditional_moments_gmr_package(package, xi)
    np.testing.assert_allclose(mean, ref_mean, atol=1e-9)
    np.testing.assert_allclose(variance, ref_variance, rtol=1e-9, atol=1e-9)
    assert np.all(variance > 0)


def test_matches_direct_evaluation_of_eqs_18_to_24():
    weights, means, covariances = random_mixture(3, 8)
    xi = np.array([-3.0, -0.5, 0.0, 1.2, 4.0])
    mean, variance = gmr(xi, weights, means, covariances)
    for i, x in enumerate(xi):
        prior = np.array([w * norm.pdf(x, m[0], np.sqrt(c[0, 0]))
                          for w, m, c in zip(weights, means, covariances, strict=True)])
        beta = prior / prior.sum()                                             # eq. (22)
        eta = means[:, 1] + covariances[:, 1, 0] / covariances[:, 0, 0] * (x - means[:, 0])  # (18)
        sigma2 = covariances[:, 1, 1] - covariances[:, 1, 0] ** 2 / covariances[:, 0, 0]  # (19)
        expected_mean = np.sum(beta * eta)                                     # eq. (24)
        expected_var = np.sum(beta * (sigma2 + eta**2)) - expected_mean**2
        assert mean[i] == pytest.approx(expected_mean, rel=1e-12, abs=1e-12)
        assert variance[i] == pytest.approx(expected_var, rel=1e-10)


def test_single_component_is_linear_regression():
    weights = np.array([1.0])
    means = np.array([[0.5, -1.0]])
    covariances = np.array([[[2.0, 0.8], [0.8, 1.0]]])
    xi = np.linspace(-4.0, 4.0, 9)
    mean, variance = gmr(xi, weights, means, covariances)
    np.testing.assert_allclose(mean, -1.0 + 0.4 * (xi - 0.5), atol=1e-12)
    np.testing.assert_allclose(variance, 1.0 - 0.8**2 / 2.0, atol=1e-12)


def test_far_extrapolation_stays_finite():
    weights, means, covariances = random_mixture(4, 9)
    xi = np.array([-1e4, -50.0, 50.0, 1e4])
    mean, variance = gmr(xi, weights, means, covariances)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(variance))
    assert np.all(variance >= 0)
    reference = GMM(n_components=4, priors=weights, means=means,
                    covariances=covariances).predict(np.array([0]), xi[:, None])
    np.testing.assert_allclose(mean, reference[:, 0], rtol=1e-9)


def test_model_forcing_is_gmr_of_the_fitted_mixtures(small_demos):
    """GMMDMP.forcing(phase) = GMR of each DOF's mixture at u = -ln(phase)/alpha1 (log coordinate)."""
    model = GMMDMP(n_components=4).fit(small_demos)
    zeta3 = np.exp(-model.alpha1 * np.linspace(0.0, 1.0, 50))
    mean, variance = model.forcing(zeta3)
    assert mean.shape == variance.shape == (50, small_demos.n_dof)
    u = -np.log(zeta3) / model.alpha1
    for dof in range(small_demos.n_dof):
        package = GMM(n_components=4, priors=model.weights_[dof], means=model.means_[dof],
                      covariances=model.covariances_[dof])
        expected = package.predict(np.array([0]), u[:, None])[:, 0]
        np.testing.assert_allclose(mean[:, dof], expected, rtol=1e-9, atol=1e-9)
        _, expected_var = conditional_moments_gmr_package(package, u[::7])
        np.testing.assert_allclose(variance[::7, dof], expected_var, rtol=1e-7)
