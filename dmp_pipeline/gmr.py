"""Gaussian mixture regression of the forcing term: eqs. (17)-(24).

Conditions a 2-D mixture over ``[xi, f]`` on the input ``xi`` and returns the
conditional mean (eq. 24) and the conditional variance (law of total variance:
``Var = sum_k beta_k (sigma_k^2 + eta_k^2) - mean^2``).
"""

from __future__ import annotations

import numpy as np

_LOG_2PI = float(np.log(2.0 * np.pi))


def gmr(xi: np.ndarray, weights: np.ndarray, means: np.ndarray,
        covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Conditional mean and variance of ``f`` given ``xi``.

    Parameters
    ----------
    xi : array of shape (T,)
        Query inputs (DMP phase values).
    weights, means, covariances : arrays of shape (K,), (K, 2), (K, 2, 2)
        Mixture over ``[xi, f]`` (input first).

    Returns
    -------
    mean, variance : arrays of shape (T,)
        ``E[f | xi]`` of eqs. (23)-(24) and ``Var[f | xi]``.
    """
    mean, variance = gmr_batch(xi, np.asarray(weights, float)[None], np.asarray(means, float)[None],
                               np.asarray(covariances, float)[None])
    return mean[:, 0], variance[:, 0]


def gmr_batch(xi: np.ndarray, weights: np.ndarray, means: np.ndarray,
              covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`gmr` for several mixtures at once (one per DOF), padded to a common K.

    ``weights`` (D, K) (zero for padding components), ``means`` (D, K, 2),
    ``covariances`` (D, K, 2, 2). Returns mean and variance of shape (T, D).
    Same equations as :func:`gmr`, vectorised over DOFs.
    """
    xi = np.asarray(xi, dtype=float).ravel()
    s_xx = covariances[:, :, 0, 0][:, :, None]
    s_fx = covariances[:, :, 1, 0][:, :, None]
    s_ff = covariances[:, :, 1, 1][:, :, None]
    gain = s_fx / s_xx
    sigma2 = s_ff - gain * s_fx                                             # eq. (19)
    dx = xi[None, None, :] - means[:, :, 0][:, :, None]                     # (D, K, T)
    eta = means[:, :, 1][:, :, None] + gain * dx                            # eq. (18)
    with np.errstate(divide="ignore"):
        log_weight = np.log(weights)[:, :, None]
    log_beta = log_weight - 0.5 * (_LOG_2PI + np.log(s_xx)) - 0.5 * dx * dx / s_xx
    log_beta -= log_beta.max(axis=1, keepdims=True)
    beta = np.exp(log_beta)
    beta /= beta.sum(axis=1, keepdims=True)                                 # eq. (22)
    mean = np.sum(beta * eta, axis=1)                                       # eq. (24)
    second = np.sum(beta * (sigma2 + eta * eta), axis=1)
    variance = np.maximum(second - mean * mean, 0.0)
    return mean.T, variance.T


def gmr_mean_batch(xi: np.ndarray, weights: np.ndarray, means: np.ndarray,
                   covariances: np.ndarray) -> np.ndarray:
    """Conditional mean only (eq. 24) for several padded mixtures: shape (T, D).

    The fast path used by rollouts. log(alpha_k N(xi; mu_k, Sigma_k)) is a
    quadratic in xi and eta_k (eq. 18) is linear in xi, so both are evaluated
    for all DOFs and components with small matrix products; the exponentials
    of eq. (22) are taken in float32 (relative error ~1e-7, far below the
    accuracy of the learned forcing term). Matches :func:`gmr_batch`'s mean to
    ~1e-4 relative; in a 7-DOF rollout the positions differ by ~1e-9 rad.
    """
    xi = np.asarray(xi, dtype=float).ravel()
    n_dof, n_comp = weights.shape
    s_xx = covariances[:, :, 0, 0]
    mu_x = means[:, :, 0]
    gain = covariances[:, :, 1, 0] / s_xx
    with np.errstate(divide="ignore"):
        log_weight = np.log(weights)
    constant = log_weight - 0.5 * (_LOG_2PI + np.log(s_xx)) - 0.5 * mu_x * mu_x / s_xx
    coefficients = np.stack([constant, mu_x / s_xx, -0.5 / s_xx], axis=-1).reshape(-1, 3)
    coefficients[~np.isfinite(coefficients[:, 0]), 1:] = 0.0
    powers = np.stack([np.ones_like(xi), xi, xi * xi])                          # (3, T)
    log_beta = (coefficients @ powers).reshape(n_dof, n_comp, xi.size)
    log_beta -= log_beta.max(axis=1, keepdims=True)
    beta = np.exp(log_beta.astype(np.float32)).astype(float)
    intercept = means[:, :, 1] - gain * mu_x                                      # eta = intercept + gain xi
    norm = beta.sum(axis=1)
    mean = (np.einsum("dkt,dk->dt", beta, intercept)
            + xi * np.einsum("dkt,dk->dt", beta, gain)) / norm
    return mean.T
