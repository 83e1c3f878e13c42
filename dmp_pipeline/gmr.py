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
    xi = np.asarray(xi, dtype=float).ravel()
    s_xx = covariances[:, 0, 0]
    s_fx = covariances[:, 1, 0]
    s_ff = covariances[:, 1, 1]
    gain = s_fx / s_xx
    sigma2 = s_ff - gain * s_fx                                   # eq. (19)
    dx = xi[None, :] - means[:, 0][:, None]                       # (K, T)
    eta = means[:, 1][:, None] + gain[:, None] * dx               # eq. (18)
    log_beta = (np.log(weights)[:, None] - 0.5 * (_LOG_2PI + np.log(s_xx))[:, None]
                - 0.5 * dx * dx / s_xx[:, None])                  # eq. (20), log domain
    log_beta -= log_beta.max(axis=0)
    beta = np.exp(log_beta)
    beta /= beta.sum(axis=0)                                      # eq. (22)
    mean = np.sum(beta * eta, axis=0)                             # eqs. (23)-(24)
    second = np.sum(beta * (sigma2[:, None] + eta * eta), axis=0)
    variance = np.maximum(second - mean * mean, 0.0)
    return mean, variance
